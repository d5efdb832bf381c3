# An interval with a negative bound.
scenario: {name: interval_negative}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[-1,5] (abs(x[1] - 1) <= 1)"   # E: bad-interval
