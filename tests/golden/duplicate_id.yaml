# Agent 2 is claimed by two families.
scenario: {name: duplicate_id}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[i] - 3) <= 1)"
  - name: b
    ids: 2..3   # E:10 duplicate-id
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[i] - 3) <= 1)"
