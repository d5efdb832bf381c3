# A normal law for an input limit: some draw would put the lower limit above the upper one.
scenario: {name: sweep_unbounded_saturation}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
sweep:
  samples: 4
  saturation:
    lower: {normal: [-1, 0.1]}   # E:12 bad-saturation
    upper: 1
