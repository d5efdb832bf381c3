# sweep.find names a dimension the campaign does not have.
scenario: {name: sweep_bad_find}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
sweep:
  samples: 4
  find: {dimension: control.rate, range: [0.01, 0.5], tolerance: 0.01}   # E:21 bad-find
