# An F task whose t* is pinned at 0 by an override, from outside its target: the hint
# says how to give an F task time (t* > 0), not to delay a G task.
scenario: {name: empty_funnel_f_due_now}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "F[0,10] (abs(x[1]) <= 1)"  # E: empty-funnel-interval
    funnel: {t_star: 0}
