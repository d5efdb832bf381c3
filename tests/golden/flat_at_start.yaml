# Agent 1 starts on the kink of |x_1 - x_2| (x_1 = x_2 = 0): d rho_1 / d x_1 = 0 at x0
# (Assumption assmprho2 (ii) fails there), as the paper's rooms do for phi_i.
scenario: {name: flat_at_start}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    tasks:
      - {for: 1, task: "F[0,5] (abs(x[1] - x[2]) <= 1) and (abs(x[2] - 5) <= 1)"}   # W:24 flat-at-start
      - {for: 2, task: "F[0,5] (abs(x[2] - 5) <= 1)"}
communication:
  - [1, 2]
