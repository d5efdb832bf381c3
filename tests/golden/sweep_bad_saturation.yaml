# Sampled input limits that are upside down: every draw would clip to an empty interval.
scenario: {name: sweep_bad_saturation}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
sweep:
  samples: 4
  saturation: {lower: 1, upper: 0}   # E:15 bad-saturation
