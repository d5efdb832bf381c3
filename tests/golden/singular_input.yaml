# x_dot = A x + B u with one input for two states: g g^T = B B^T is singular.
scenario: {name: singular_input}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics:   # E: singular-input
      model: linear
      A: [[0, 0], [0, 0]]
      B: [[1], [0]]
    initial: {x: [3, 0]}
    task: "F[0,10] (norm(x[1]) <= 1)"
