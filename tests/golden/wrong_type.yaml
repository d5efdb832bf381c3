# A state size must be an integer.
scenario: {name: wrong_type}
agents:
  - name: a
    ids: 1
    state: {x: two}   # E: wrong-type
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[1] - [1, 1]) <= 1)"
