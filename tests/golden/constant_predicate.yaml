# A predicate that reads no state is always true or always false.
scenario: {name: constant_predicate}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (1 <= 2)"   # E:21 constant-predicate
