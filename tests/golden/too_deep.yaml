# An expression nested deeper than the parser's limit (here 120 unary minus signs).
scenario: {name: too_deep}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (------------------------------------------------------------------------------------------------------------------------x[1] >= -1)"   # E: too-deep
