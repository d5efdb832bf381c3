# A physically impossible task (tests/test_simulate.py): a room asked to get warmer than its heater.
#
# One thermal room (model thermal_room, Sec. V-A without neighbours):
#   T_dot = (-2 alpha - alpha_e) T + alpha_e T_e + alpha_h (T_h - T) nu
# must reach |T - 58| <= 2, i.e. T >= 56, above the heater temperature T_h = 55.
# g(T) = alpha_h (T_h - T) vanishes at T = T_h and the drift is negative there
# ((-2 alpha - alpha_e) T_h + alpha_e T_e = -6.1), so T(t) < T_h for every input and every
# t: rho(t) = 2 - |T - 58| < -1. `check` accepts the scenario (rho_opt = 2 > 0, concave
# predicate, g g^T > 0 at the initial state - Assumption assmp:lipschitz asks it for all x,
# the tool checks it at x0), and the funnel's lower bound reaches r > 0 at t* = 5 (F[0,10]),
# so the exact closed loop must leave its funnel before t = 5, whatever the controller does.
# A correct simulation stops there ("agent 1 left its funnel at t = ...", about t = 2.28)
# and never shows T >= T_h; the task is not satisfied.
scenario:
  name: hotter_than_heater
  description: a room asked to get warmer than its heater - the robustness must leave its funnel

parameters:
  alpha: 0.05
  alpha_e: 0.008
  alpha_h: 0.12
  T_e: -20
  T_h: 55

agents:
  - name: room
    ids: 1
    state: {T: 1}
    dynamics: {model: thermal_room}
    initial: {T: 50}
    task: "F[0,10] (|T[1] - 58| <= 2)"
