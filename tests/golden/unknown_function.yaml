# Only the expression language's own functions exist.
scenario: {name: unknown_function}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (tanh(x[1]) <= 0.5)"   # E:21 unknown-function
