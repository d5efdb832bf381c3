# A platoon of four unicycles (differential-drive ground robots): the leader drives into a
# box, each follower keeps station behind the one ahead of it. Our own scenario, not the
# paper's; it shows the unicycle model, a component of a vector state inside a task
# (q[1][0]) and an open chain (chain: true).
#
# Dynamics (model unicycle): a unicycle with axle midpoint p, heading theta, forward speed v
# and turn rate w has p_dot = v [cos theta, sin theta], theta_dot = w: two inputs for three
# states, so g g^T is singular and Assumption assmp:lipschitz fails for (p, theta). The
# standard remedy (near-identity diffeomorphism) steers the look-ahead point
#   q = p + d [cos theta, sin theta],   q_dot = R(theta) diag(1, d) [v, w],   theta_dot = w,
# at distance d = lookahead ahead of the axle: g restricted to q has determinant d, so
# g g^T > 0 on q everywhere. The state is [q; theta]: tasks are written on q (a task
# reading theta is refused, [unsteered-state]); theta follows, and the plots draw q.
#
# Tasks, with e_x = [1, 0]:
#   phi_1 = F[0,20] G[0,10] (8 <= q_1,x <= 9) and (3 <= q_1,y <= 4)      the leader's box
#   phi_i = F[0,25] G[0,5] ||q_i - q_{i-1} + 1.5 e_x|| <= 0.5,  i = 2..4    station keeping
# so the task dependency graph is the chain 4 -> 3 -> 2 -> 1: one cluster {1, 2, 3, 4},
# no coupling, Theorem thm:main_dag. Each follower talks to the unicycle ahead of it
# (communicates_with: ["i-1"]); the leader has no one ahead, and chain: true skips that
# missing neighbour instead of reporting it.
scenario:
  name: unicycles
  description: a platoon of four unicycles steered through their look-ahead points

parameters:
  d: 0.2            # look-ahead distance [m]
  gap: 1.5          # station-keeping distance behind the unicycle ahead [m]

agents:
  - name: unicycle
    ids: 1..4
    chain: true                              # an open chain: unicycle 1 has no i-1
    state: {q: 2, theta: 1}                  # q: the look-ahead point, theta: the heading
    position: q
    heading: theta
    dynamics:
      model: unicycle
      params: {lookahead: d}
    initial:
      - {for: 1, q: [0, 0],    theta: 0}
      - {for: 2, q: [-1, 1],   theta: pi/2}
      - {for: 3, q: [-2, -1],  theta: -pi/2}
      - {for: 4, q: [-4, 0.5], theta: pi}
    communicates_with: ["i-1"]
    tasks:
      - for: 1
        task: "F[0,20] G[0,10] (q[1][0] >= 8) and (q[1][0] <= 9) and (q[1][1] >= 3) and (q[1][1] <= 4)"
      - for: 2..4
        task: "F[0,25] G[0,5] (norm(q[i] - q[i-1] + [gap, 0]) <= 0.5)"

report:
  focus: [1, 2, 3, 4]
