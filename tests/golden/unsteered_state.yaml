# A unicycle's heading follows its look-ahead point: no input steers it on its own, so
# g g^T > 0 (Assumption assmp:lipschitz) fails on the states this task reads.
scenario: {name: unsteered_state}
agents:
  - name: cart
    ids: 1
    state: {q: 2, theta: 1}
    dynamics: {model: unicycle, params: {lookahead: 0.2}}
    initial: {q: [0, 0], theta: 0}
    task: "F[0,10] (norm(q[1] - [3, 1]) <= 0.5) and (abs(theta[1] - 1) <= 0.2)"   # E:58 unsteered-state
