# 1 reads 2, 2 reads 3, 3 reads 1: the task dependency graph is cyclic.
scenario: {name: task_cycle}
agents:
  - name: a
    ids: 1..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: 0}
      - {for: 2, x: 1}
      - {for: 3, x: 2}
    tasks:
      - {for: 1, task: "G[0,10] (abs(x[1] - x[2]) <= 2 and abs(x[1]) <= 5)"}   # E: task-cycle
      - {for: 2, task: "G[0,10] (abs(x[2] - x[3]) <= 2 and abs(x[2]) <= 5)"}
      - {for: 3, task: "G[0,10] (abs(x[3] - x[1]) <= 3 and abs(x[3]) <= 5)"}
communication: [[1, 2], [2, 3], [1, 3]]
