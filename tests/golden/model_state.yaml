# A 2x2 matrix A for a scalar state.
scenario: {name: model_state}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: linear, A: [[0, 0], [0, 0]], B: [[1], [0]]}   # E:15 model-state
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
