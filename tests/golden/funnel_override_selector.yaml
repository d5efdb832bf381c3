# A funnel override selects an id that is not a member of the family it is written under.
scenario: {name: funnel_override_selector}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "F[0,10] (abs(x[i]) <= 1)"
    funnel: {for: 7, gamma_0: 3}   # E:19 index-out-of-range
