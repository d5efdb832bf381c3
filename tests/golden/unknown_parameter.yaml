# SET: kk=2
# --set kk=2, but the scenario's only parameter is k.
scenario: {name: unknown_parameter}
parameters:   # E: unknown-parameter
  k: 1
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "F[0,10] (abs(x[1] - k) <= 1)"
