# A range that selects no agent is a mistake, not an empty rule.
scenario: {name: empty_selector}
agents:
  - name: a
    ids: 1..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    tasks:
      - {for: "1..3", task: "F[0,10] (x[i] >= 1)"}
      - {for: "3..2", task: "F[0,10] (x[i] >= 2)"}   # E:16 empty-selector
