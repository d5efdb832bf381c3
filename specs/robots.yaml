# yaml-language-server: $schema=../stlagc_cli/language/scenario.schema.json
# Sec. V-B of the paper: five omnidirectional robots (three wheels each).
#
# Dynamics (model omni_robot): x_dot_i = A_i (B_i^T)^-1 R_i u_i - f_i(x), with state
# x_i = [p_i; theta_i], wheel radius R_i = 0.02 m and body radius L_i = 0.2 m; u_i are the
# three wheel rates.
#
# Coupling: the paper's term is f_i(x) = sum_{j in N_i^a} k_i [p_i - p_j; 0] / (||p_i - p_j|| + 0.00001)
# with k_i = 0.1, entering with a MINUS sign as printed in the paper (x_dot = ... - f_i).
# We keep that sign: h_i = -k (p_i - p_j)/(||p_i - p_j|| + 1e-5), which pulls robot i towards j.
# Adversarial neighbours: N_2^a = {4}, N_3^a = {4, 5}, N_4^a = {2, 3}, N_5^a = {3}.
#
# Tasks phi_1..phi_5 as in Sec. V-B; the clusters are {1,2,3} and {4,5}, and the cluster
# interconnection graph is cyclic (2 <-> 4, 3 <-> 4, 3 <-> 5), so Theorem thm:main applies.
scenario:
  name: robots
  description: Sec. V-B - five omnidirectional robots, clusters {1,2,3} and {4,5}
  departures:
    - paper: "sec: case"
      note: "the coupling enters with the minus sign printed in the dynamics (x_dot = ... - f_i(x)), which
        pulls robot i towards its adversarial neighbours, although the text calls f_i a collision-avoidance
        term; the spec keeps the printed sign"

parameters:
  k: 0.1            # coupling gain k_i
  eps: 0.00001      # the paper's regularisation in the coupling denominator
  R: 0.02           # wheel radius [m] (a parameter, so that a campaign can perturb the plant's)

options:
  soft_min: 10      # eta of the soft-min for the conjunctions (Sec. II-A)

agents:
  - name: robot
    ids: 1..5
    state: {p: 2, theta: 1}
    position: p
    heading: theta
    dynamics:
      model: omni_robot
      params: {wheel_radius: R, body_radius: 0.2}
    coupling:
      - {for: 2, neighbours: [4],    terms: {p: "-k*(p - p[j])/(norm(p - p[j]) + eps)"}}
      - {for: 3, neighbours: [4, 5], terms: {p: "-k*(p - p[j])/(norm(p - p[j]) + eps)"}}
      - {for: 4, neighbours: [2, 3], terms: {p: "-k*(p - p[j])/(norm(p - p[j]) + eps)"}}
      - {for: 5, neighbours: [3],    terms: {p: "-k*(p - p[j])/(norm(p - p[j]) + eps)"}}
    initial:
      - {for: 1, p: [2, 2],  theta: -pi/4}
      - {for: 2, p: [4, 0],  theta: 0}
      - {for: 3, p: [6, 2],  theta: pi/4}
      - {for: 4, p: [8, 0],  theta: 0}
      - {for: 5, p: [10, 2], theta: -pi/4}
    tasks:
      - for: 1
        task: "F[0,40] G[0,20] (norm(p[1] - p[2]) <= 1) and (norm(p[1] - p[3]) <= 1)"
      - for: 2
        task: "F[0,40] G[0,20] (norm(p[2] - p[3]) <= 1) and (abs(deg(theta[2]) - deg(theta[3])) <= 7.5)"
      - for: 3
        task: "F[0,40] G[0,20] (norm(p[3] - [14, 7]) <= 0.1) and (abs(deg(theta[3])) <= 7.5)"
      - for: 4
        task: "F[0,40] G[0,20] (norm(p[4] - [14, 7.5]) <= 0.1) and (abs(deg(theta[4])) <= 7.5)"
      - for: 5
        task: "F[0,40] G[0,20] (norm(p[5] - p[4]) <= 1)"

communication:      # the solid lines of Fig. fig:robotnetwork: exactly the task dependencies
  - [1, 2]
  - [1, 3]
  - [2, 3]
  - [4, 5]

report:
  focus: [1, 2, 3, 4, 5]

# stlagc sweep specs/robots.yaml --out DIR: what happens when reality differs from the model.
# The controller is synthesised on the nominal scenario above; each sample's plant starts
# within 0.25 m of the paper's positions, has a wheel radius within +-10 % of R and is pushed
# by a bounded, piecewise-constant disturbance on the positions.
sweep:
  samples: 200
  seed: 1
  initial:
    - {family: robot, p: {offset: [-0.25, 0.25]}}
  plant:
    R: {relative: 0.1}
  disturbance: {state: p, bound: 0.01, kind: piecewise_constant, hold: 2.0}
  falsify: {budget: 60, objective: robustness}
