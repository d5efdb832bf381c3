# Hypotheses ledger, cause plant-mismatch (tests/test_ledger.py): the controller is synthesised
# for k = 0.001, the plant couples agent 2 into agent 3 with k = 0.002.
#
# Built on specs/example1.yaml (Example eg2 of the paper: three agents, clusters {1,2}, {3}).
scenario:
  name: plant
  description: example1 on a plant whose coupling is twice the model's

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
  parameters: {k: 0.002}
