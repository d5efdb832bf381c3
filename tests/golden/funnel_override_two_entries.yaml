# Two overrides of one parameter for two agents of one rule: each error is located at the
# entry that set that agent's value (locations are keyed by entry and parameter).
scenario: {name: funnel_override_two_entries}
agents:
  - name: a
    ids: 1..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "F[0,10] (abs(x[i]) <= 1)"
    funnel:
      - {for: 1, r: 5}     # E:21 override-out-of-interval
      - {for: 2, r: 0.1}
      - {for: 3, r: 7}     # E:21 override-out-of-interval
