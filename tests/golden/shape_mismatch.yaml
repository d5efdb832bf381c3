# A position of size 2 minus a vector of size 3.
scenario: {name: shape_mismatch}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[1] - [1, 2, 3]) <= 1)"   # E:26 shape-mismatch
