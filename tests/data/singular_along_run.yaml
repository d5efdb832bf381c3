# g = cos(th) becomes singular along the run (tests/test_assumptions.py): the target th ~ 2
# lies beyond th = pi/2, where g vanishes. At x0 g g^T = 1 (the x0 check passes); the funnel's
# region {rho >= rho_max - gamma_0} contains th = pi/2, so check warns
# (singular-input-region), and simulate stops at the funnel exit next to th = pi/2 with the
# input growing without bound, and names that cause in the event.
scenario: {name: cosg, description: g = cos(th) vanishes at th = pi/2 on the way to the target}
agents:
  - name: a
    ids: 1
    state: {th: 1}
    dynamics:
      model: expression
      f: {th: "0"}
      g: [["cos(th)"]]
    initial: {th: 0}
    task: "F[0,5] (abs(th[1] - 2) <= 0.2)"
