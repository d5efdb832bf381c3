# Negating a conjunction needs a disjunction (De Morgan).
scenario: {name: fragment_negation}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "G[0,10] not (x[1] <= 1 and x[1] >= -1)"   # E: fragment-negation
