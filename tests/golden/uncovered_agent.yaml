# The task rules leave agent 3 without a task.
scenario: {name: uncovered_agent}
agents:
  - name: a
    ids: 1..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    tasks:
      - {for: 1..2, task: "F[0,10] (abs(x[i] - 3) <= 1)"}   # E:7 uncovered-agent
