# A predicate compares two scalars.
scenario: {name: vector_predicate}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (x[1] <= [1, 1])"   # E:21 vector-predicate
