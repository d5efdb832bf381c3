# 'c' is neither a parameter nor an index variable.
scenario: {name: unknown_name}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - c) <= 1)"   # E:32 unknown-name
