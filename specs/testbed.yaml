# yaml-language-server: $schema=../stlagc_cli/language/scenario.schema.json
# Five differential-drive robots under the Robotarium's published limits (a shared multi-robot
# testbed, Georgia Tech): our own scenario, not the paper's. README "Sampled-data control and
# networks" reports what it does at the testbed's rate, with delays and lost messages.
#
# The robot (model unicycle, steered through its look-ahead point q = p + d [cos theta, sin theta],
# see specs/unicycles.yaml): u = [v, w], forward speed [m/s] and turn rate [rad/s].
# Limits (the Robotarium's simulator: time_step 0.033 s, max_linear_velocity 0.2 m/s,
# wheel_radius 0.016 m, base_length 0.105 m):
#   each wheel's rim speed r * omega_wheel is limited so that |v| <= 0.2 m/s; with
#   v = (v_R + v_L)/2 and w = (v_R - v_L)/L (L = 0.105 m the axle), |v_R|, |v_L| <= 0.2 m/s gives
#   |w| <= 2 * 0.2 / 0.105 = 3.81 rad/s (turning on the spot). The wheel radius r = 0.016 m only
#   converts this to wheel rates (0.2 / 0.016 = 12.5 rad/s). The box |v| <= 0.2, |w| <= 3.81 below
#   over-approximates the diamond |v| + L |w| / 2 <= 0.2 the wheels allow (a box is what inputs:
#   declares); simulate saturates the controller's output there, outside Theorem theorem.
# Arena: 3.2 m x 2 m, centred at the origin (x in [-1.6, 1.6], y in [-1, 1]); every goal lies
# inside it, 0.2 m or more from its walls; the tasks do not constrain the path (no wall task).
#
# Tasks (collaborative):
#   phi_1 = F[0,20] G[0,10] ||q_1 - [1.0, 0.5]|| <= 0.15          the leader's goal region
#   phi_2 = F[0,25] G[0,5] ||q_2 - q_1 - [-0.3,  0.3]|| <= 0.1     a formation on the leader
#   phi_3 = F[0,25] G[0,5] ||q_3 - q_1 - [-0.3, -0.3]|| <= 0.1
#   phi_4 = F[0,25] G[0,5] ||q_4 - q_5|| <= 0.2                    a rendezvous of 4 and 5
#   phi_5 = F[0,25] G[0,5] ||q_5 - [-1.0, -0.5]|| <= 0.15          where 5 waits
# Clusters {1, 2, 3} and {4, 5}; the links are exactly the task dependencies, so a network
# (network:) carries every state a controller needs.
scenario:
  name: testbed
  description: five Robotarium-class unicycles - a goal, a formation, a rendezvous (30 Hz, |v| <= 0.2 m/s)

parameters:
  d: 0.05           # look-ahead distance [m]

options:
  control: {period: 0.033}      # the Robotarium's time_step
  funnel: {sampled: true}       # t* and gamma_inf for the held input (README "Funnels a sampled loop can hold")

agents:
  - name: robot
    ids: 1..5
    state: {q: 2, theta: 1}
    position: q
    heading: theta
    dynamics:
      model: unicycle
      params: {lookahead: d}
    inputs: {lower: [-0.2, -3.81], upper: [0.2, 3.81]}
    initial:
      - {for: 1, q: [-0.2, 0.0],  theta: 0}
      - {for: 2, q: [-0.6, 0.4],  theta: 0}
      - {for: 3, q: [-0.6, -0.4], theta: 0}
      - {for: 4, q: [0.4, -0.6],  theta: pi}
      - {for: 5, q: [-0.4, -0.2], theta: -pi/2}
    tasks:
      - {for: 1, task: "F[0,20] G[0,10] (norm(q[1] - [1.0, 0.5]) <= 0.15)"}
      - {for: 2, task: "F[0,25] G[0,5] (norm(q[2] - q[1] - [-0.3, 0.3]) <= 0.1)"}
      - {for: 3, task: "F[0,25] G[0,5] (norm(q[3] - q[1] - [-0.3, -0.3]) <= 0.1)"}
      - {for: 4, task: "F[0,25] G[0,5] (norm(q[4] - q[5]) <= 0.2)"}
      - {for: 5, task: "F[0,25] G[0,5] (norm(q[5] - [-1.0, -0.5]) <= 0.15)"}

communication:
  - [1, 2]
  - [1, 3]
  - [4, 5]

report:
  focus: [1, 2, 3, 4, 5]

# stlagc sweep specs/testbed.yaml --out DIR: the deployment's clock. Each sample starts within
# 5 cm of the positions above and loses up to 10 % of the messages on every link; find:
# bisects the control period (4 samples per point, those same draws).
sweep:
  samples: 8
  seed: 1
  initial:
    - {family: robot, q: {offset: [-0.05, 0.05]}}
  network: {loss: {uniform: [0.0, 0.1]}}
  find: {dimension: control.period, range: [0.02, 0.2], samples: 4, tolerance: 0.005}
