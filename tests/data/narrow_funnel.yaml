# A scenario built to FAIL (tests/test_simulate.py): the robustness of agent 1 leaves its funnel.
#
# Agent 1 (cart) is a scalar single integrator with a tiny input gain, x_dot = 1e-3 u + k y,
# disturbed through a coupling by agent 2 (source), an uncontrolled unstable mode
# y_dot = 2 y (task `true`: no funnel, no input). Agent 1's contract assumes nothing about
# agent 2 (it has no funnel), so the disturbance k y(t) = 0.01 e^{2t} is unbounded.
# The funnel controller's input J eps grows without bound only at the funnel's edge; in a
# simulation it is finite (the solver resolves the edge only to its tolerances, the
# controller clips the modulated error 1e-9 inside (-1, 0)), so the disturbance wins within
# the horizon and rho_1 = 2 - |x| crosses its lower bound rho_max - gamma(t).
# The simulation must stop there with "agent 1 left its funnel at t = ..." (a terminal
# event), not integrate into NaNs.
#
# Agent 3 (bystander) is an unrelated, well-behaved single integrator with its own task
# (a separate task rule); it stays inside its funnel and must not be reported.
scenario:
  name: narrow_funnel
  description: tiny input gain and an unbounded coupling disturbance - agent 1 leaves its funnel

parameters:
  k: 1.0

agents:
  - name: cart
    ids: 1
    state: {x: 1}
    dynamics:
      model: single_integrator
      params: {gain: 0.001}
    coupling: {terms: {x: "k*y[2]"}}
    initial: {x: 1}
    task: "G[0,10] (|x[1]| <= 2)"

  - name: source
    ids: 2
    state: {y: 1}
    dynamics: {model: linear, A: [[2]], B: [[1]]}
    initial: {y: 0.01}
    task: "G[0,10] true"

  - name: bystander
    ids: 3
    state: {z: 1}
    dynamics: {model: single_integrator}
    initial: {z: 0.5}
    task: "G[0,10] (z[3] <= 3) and (z[3] >= -3)"
