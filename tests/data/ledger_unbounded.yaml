# Hypotheses ledger, cause ill-posed-unbounded (tests/test_ledger.py): Assumption assmprho1 (ii)
# (well-posedness) is what the paper needs for bounded solutions. Agent 1's task
# |x_1 - x_2| <= 1 (from x_1(0) = 0.5) is invariant when both states shift together (check
# warns ill-posed). Agent 2 has no task of its own (G[0,10] true: no funnel) and is an unstable
# mode x_2' = 1.5 x_2 + u_2; eq. controller gives it the term of agent 1's task, which reads
# x_2, so the pair is held together but nothing acts on the common mode: both grow past the
# ledger's bound 1000 (1 + max |x(0)|) = 2000 at t ~ 10. The task is satisfied; the run is
# outside the theorem, and the ledger says why.
scenario:
  name: unbounded
  description: a relative task following an unstable mode - satisfied, unbounded, outside the theorem
agents:
  - name: follower
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0.5}
    task: "G[0,10] (abs(x[1] - x[2]) <= 1)"
  - name: mode
    ids: 2
    state: {x: 1}
    dynamics: {model: linear, A: [[1.5]], B: [[1.0]]}
    initial: {x: 1}
    task: "G[0,10] true"
communication:
  - [1, 2]
