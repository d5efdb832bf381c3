# Agent 1's task reads agent 2, but no communication link joins them.
scenario: {name: missing_link}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: 0}
      - {for: 2, x: 1}
    tasks:
      - {for: 1, task: "G[0,10] (abs(x[1] - x[2]) <= 2 and abs(x[1]) <= 5)"}   # E: missing-link
      - {for: 2, task: "F[0,10] (abs(x[2] - 3) <= 1)"}
