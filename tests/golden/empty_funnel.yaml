# The task is optimally satisfied at t = 0: rho(x0) = rho_opt, no rho_max exists.
scenario: {name: empty_funnel}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1]) <= 1)"   # E: empty-funnel-interval
