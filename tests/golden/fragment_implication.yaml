# Implication is a disjunction in disguise.
scenario: {name: fragment_implication}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "G[0,10] (x[1] >= 0 -> x[1] <= 1)"   # E: fragment-implication
