# The controller demands u = -36.1 at t = 0+ from x = 1.05 (rho(x0) close to rho_max); the
# family's input is limited to [-10, 10], so simulate will saturate it (outside Theorem theorem).
scenario: {name: input_limit_at_start}
agents:
  - name: a    # W: input-limit-at-start
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    inputs: {lower: [-10], upper: [10]}
    initial: {x: 1.05}
    task: "F[0,10] G[0,5] (abs(x[1] - 1) <= 0.2)"
