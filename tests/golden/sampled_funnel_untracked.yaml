# A weak actuator (x' = 0.01 u) that must cover 30 units in 10 s: at 0.1 from the funnel's edge
# its controller follows a far slower decay than eq. funnelpara2 allows, so a sampled run
# rides the funnel's edge, where no period holds it.
scenario: {name: sampled_funnel_untracked}
options:
  control: {period: 0.001}
  funnel: {sampled: true}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: linear, A: [[0]], B: [[0.01]]}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 30) <= 1)"    # W: sampled-funnel-untracked
