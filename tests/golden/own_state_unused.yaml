# Agent 1's task reads only agent 2's state: agent 1's input cannot move its robustness
# (Assumption assmprho2 (ii)); before the check, this passed and then failed in simulate.
scenario: {name: own_state_unused}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: 0}
      - {for: 2, x: 0.5}
    tasks:
      - {for: 1, task: "F[0,5] (abs(x[2] - 3) <= 0.5)"}   # E:24 own-state-unused
      - {for: 2, task: "F[0,5] (abs(x[2] - 1) <= 0.5)"}
communication:
  - [1, 2]
