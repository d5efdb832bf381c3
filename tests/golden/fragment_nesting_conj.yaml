# G inside F, but not as F[a,b] G[c,d]: under a conjunction.
scenario: {name: fragment_nesting_conj}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1]) <= 2 and G[0,2] (abs(x[1]) <= 1))"   # E:40 fragment-nesting
