# Agent 2's task reads 10*x[1], so its term enters agent 1's input ten times as large as its
# own. The task is due at t = 0 (t* = 0): gamma_0 = rho_max - r is the upper end of its
# interval and leaves rho(x0) below the funnel's middle, so no gamma_0 lowers that gain.
# The term alone is 63.8 against max_initial_input = 50: narrowing cannot meet the bound.
scenario: {name: initial_input_bound_missed}
communication: [[1, 2]]
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: 0}
      - {for: 2, x: 0.1}
    tasks:
      - {for: 1, task: "F[0,10] G[0,5] (abs(x[1] - 1) <= 2)"}    # W: initial-input-bound-missed
      - {for: 2, task: "G[0,5] (abs(x[2] - 10*x[1]) <= 0.2 and abs(x[2]) <= 10)"}
