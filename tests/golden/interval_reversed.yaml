# An interval [a, b] with a > b.
scenario: {name: interval_reversed}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[10,5] (abs(x[1] - 1) <= 1)"   # E: bad-interval
