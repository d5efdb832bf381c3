# 'mod' is index arithmetic; of a state it has no gradient.
scenario: {name: mod_of_state}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[1] mod 2 <= 1)"   # E:21 mod-of-state
