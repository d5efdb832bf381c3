# Hypotheses ledger, cause outside-funnel-at-start (tests/test_ledger.py): the plant starts where
# rho_1(x(0)) lies outside the funnel synthesised for the scenario's x0, so Theorem theorem's
# initial condition rho_max - gamma_0 < rho(x(0)) < rho_max fails.
#
# Built on specs/example1.yaml (Example eg2 of the paper: three agents, clusters {1,2}, {3}).
scenario:
  name: start_outside
  description: example1 deployed from a start outside agent 1's funnel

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
  initial:
    - {family: pair, for: 1, x: [0, 0]}
