# An F G task that must hold from t = 0 (a = b = c = 0), from outside its target: the hint
# says to delay the inner window, not to write a G task.
scenario: {name: empty_funnel_fg_due_now}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "F[0,0] G[0,10] (abs(x[1]) <= 1)"  # E: empty-funnel-interval
