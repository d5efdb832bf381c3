# A user value for r outside its interval (0, rho_max).
scenario: {name: funnel_override}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 3}
    task: "F[0,10] (abs(x[1]) <= 1)"
    funnel: {r: 5}   # E:17 override-out-of-interval
