# F G is the only nesting in the fragment: F inside F G is not.
scenario: {name: fragment_nesting}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] G[0,5] F[0,2] (x[1] <= 1)"   # E: fragment-nesting
