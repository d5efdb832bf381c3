# x[i/2] is agent 0.5 for i = 1.
scenario: {name: non_integer_index}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[i] - x[i/2]) <= 1)"   # E:34 non-integer-index
