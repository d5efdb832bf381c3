# Disjunction is outside the fragment.
scenario: {name: fragment_disjunction}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "G[0,10] (x[1] <= 1 or x[1] >= -1)"   # E: fragment-disjunction
