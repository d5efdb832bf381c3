# abs takes one argument.
scenario: {name: function_arity}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1], 3) <= 1)"   # E:21 function-arity
