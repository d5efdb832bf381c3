# Agent 2 gets two initial states.
scenario: {name: overlapping_rules}
agents:
  - name: a
    ids: 1..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1..2, x: 0}   # E:7 overlapping-rules
      - {for: 2..3, x: 1}
    task: "F[0,10] (abs(x[i] - 3) <= 1)"
