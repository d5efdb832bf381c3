# Hypotheses ledger, cause disturbance (tests/test_ledger.py): a piecewise-constant w(t) of
# bound 0.05 pushes the state x of every agent that has one (agents 1, 2 and 3).
#
# Built on specs/example1.yaml (Example eg2 of the paper: three agents, clusters {1,2}, {3}).
scenario:
  name: disturbance
  description: example1 with a small disturbance on every position

parameters:
  k: 0.001          # strength of the coupling 2 -> 3 (our choice)

agents:
  - name: pair      # agents 1 and 2, cluster I_1
    ids: 1..2
    state: {x: 2}
    position: x
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: [40, 10]}
      - {for: 2, x: [41, 11]}
    tasks:
      - {for: 1, task: "G[0,10] (norm(x[1] - x[2]) <= 3)"}
      - {for: 2, task: "F[5,10] (norm(x[2] - [50, 20]) <= 5)"}

  - name: loner     # agent 3, cluster I_2
    ids: 3
    state: {x: 2}
    position: x
    dynamics: {model: single_integrator}
    coupling:
      terms: {x: "k*(x[2] - x[3])"}     # agent 2's state enters agent 3's dynamics
    initial: {x: [22, 76]}
    task: "G[0,10] (norm(x[3] - [20, 80]) <= 10)"

communication:
  - [1, 2]

deployment:
  disturbance: {state: x, bound: 0.05, kind: piecewise_constant, hold: 1.0, seed: 1, sample: 0}
