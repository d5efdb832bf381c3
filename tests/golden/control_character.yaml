# A control character is reported where it is, on one line.
scenario: {name: control_character}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[1] >=  1)"   # E:29 yaml-syntax
