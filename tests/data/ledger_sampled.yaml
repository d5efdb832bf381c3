# example1's team with its controllers at 20 Hz: outside the continuous-time theorem
# (the ledger's sampled-control cause), every agent from t = 0.
scenario: {name: ledger_sampled}
parameters: {k: 0.001}
options:
  control: {period: 0.05, delay: 0.01}
agents:
  - name: pair
    ids: 1..2
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: [40, 10]}
      - {for: 2, x: [41, 11]}
    tasks:
      - {for: 1, task: "G[0,10] (norm(x[1] - x[2]) <= 3)"}
      - {for: 2, task: "F[5,10] (norm(x[2] - [50, 20]) <= 5)"}
  - name: loner
    ids: 3
    state: {x: 2}
    dynamics: {model: single_integrator}
    coupling:
      terms: {x: "k*(x[2] - x[3])"}
    initial: {x: [22, 76]}
    task: "G[0,10] (norm(x[3] - [20, 80]) <= 10)"
communication:
  - [1, 2]
