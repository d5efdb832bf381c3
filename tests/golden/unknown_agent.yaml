# A predicate reads agent 7, which does not exist.
scenario: {name: unknown_agent}
agents:
  - name: a
    ids: 1..2
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[i] - x[7]) <= 1)"   # E:33 index-out-of-range
