# A campaign that samples a family the scenario does not have.
scenario: {name: sweep_unknown_family}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
sweep:
  samples: 4
  initial:
    - {family: b, x: {offset: [-0.1, 0.1]}}   # E:16 unknown-family
