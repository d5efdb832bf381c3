# A predicate reads a state component no agent has.
scenario: {name: unknown_state}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(y[1] - [1, 1]) <= 1)"   # E:26 unknown-state
