# Agents 1 and 2 form one cluster (1 reads 2), yet 2's state enters 1's dynamics.
scenario: {name: coupling_in_cluster}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    coupling:
      - {for: 1, terms: {x: "0.1*(x[2] - x[1])"}}   # E: coupling-in-cluster
    initial:
      - {for: 1, x: 0}
      - {for: 2, x: 1}
    tasks:
      - {for: 1, task: "G[0,10] (abs(x[1] - x[2]) <= 2 and abs(x[1]) <= 5)"}
      - {for: 2, task: "F[0,10] (abs(x[2] - 3) <= 1)"}
communication: [[1, 2]]
