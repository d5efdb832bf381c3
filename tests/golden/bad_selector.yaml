# A selector's step must be positive.
scenario: {name: bad_selector}
agents:
  - name: a
    ids: 1..4
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[i] - 3) <= 1)"
    funnel: [{for: "1..4 by 0", gamma_0: 5}]   # E:21 bad-selector
