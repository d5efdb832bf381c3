# A scenario built to FAIL (tests/test_simulate.py): the robustness must leave its funnel.
#
# One thermal room (model thermal_room, Sec. V-A without neighbours):
#   T_dot = (-2 alpha - alpha_e) T + alpha_e T_e + alpha_h (T_h - T) nu
# must reach |T - 58| <= 2, i.e. T >= 56, above the heater temperature T_h = 55.
# g(T) = alpha_h (T_h - T) vanishes at T = T_h and the drift is negative there, so T < T_h
# for every input: rho(t) = 2 - |T - 58| <= -1 for all t. `check` accepts the scenario
# (rho_opt = 2 > 0, concave predicate, g g^T > 0 at the initial state: Assumption
# assmp:lipschitz is only checked at x0), the funnel's lower bound reaches r > 0 at t* = 5
# (F[0,10]), so the robustness must cross the lower bound rho_max - gamma(t) before t = 5,
# whatever the controller does. The simulation must stop there with
# "agent 1 left its funnel at t = ..." (a terminal event), not integrate into NaNs.
scenario:
  name: narrow_funnel
  description: a room asked to get warmer than its heater - the robustness leaves its funnel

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
