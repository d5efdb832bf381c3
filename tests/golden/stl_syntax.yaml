# A missing comma in the interval: the caret points into the task string.
scenario: {name: stl_syntax}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0 10] (abs(x[1] - 1) <= 1)"   # E: stl-syntax
