# 1e400 overflows to inf: an interval bound must be finite.
scenario: {name: interval_infinite}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,1e400] (abs(x[1] - 3) <= 1)"   # E: bad-interval
