# A deployment whose input limits are upside down.
scenario: {name: deployment_bad_saturation}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
deployment:
  saturation: [1, -1]   # E:15 bad-saturation
