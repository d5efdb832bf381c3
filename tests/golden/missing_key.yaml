# A linear model needs both A and B.
scenario: {name: missing_key}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: linear, A: [[0]]}   # E:15 missing-key
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
