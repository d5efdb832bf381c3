# yaml-language-server: $schema=../stlagc_cli/language/scenario.schema.json
# Sec. V-A of the paper: temperature regulation of a circular building with N rooms.
#
# Room i:  T_dot_i = a T_i + d (T_{i-1} + T_{i+1}) + alpha_h T_h nu_i + alpha_e T_e
# with a = -2 alpha - alpha_e - alpha_h nu_i and d = 0.8 alpha. The heater valve nu_i is the
# input, so the model is control-affine with g_i(T) = alpha_h (T_h - T_i) (model thermal_room);
# the neighbour terms are the coupling h_i(w_i), w_i = [T_{i-1}; T_{i+1}], around the ring
# (T_0 = T_N, T_{N+1} = T_1): the family is a ring, so indices wrap.
#
# Tasks (paper, with 999 = N-1 and 1000 = N):
#   phi_1     = F[0,5] G[10,20] (|T_1 - T_{N-1}| <= 2) and (|T_1 - T_3| <= 2) and (|T_1 - 23| <= 0.5)
#   phi_2     = F[0,5] G[10,20] (|T_2 - T_N| <= 2) and (|T_2 - T_4| <= 2) and (|T_2 - 29| <= 0.5)
#   phi_i     = F[0,5] G[10,20] (|T_i - T_{i+2}| <= 2),  i = 3..N-2
#   phi_{N-1} = F[0,25] (|T_{N-1} - 23| <= 0.5),  phi_N = F[0,25] (|T_N - 29| <= 0.5)
# Clusters: odd rooms and even rooms; the ring couplings join them both ways (cyclic
# cluster graph, Theorem thm:main).
#
# Two options depart from the paper's letter, and the tool reports both:
# * smoothing: |s| -> sqrt(s^2 + delta^2) in the predicates (conservative: it only lowers
#   the robustness) removes chattering at |T_i - T_{i+2}| = 0, where the phi_i start;
# * relax_rho_max: the initial temperatures give rho(x0) = rho_opt for phi_i, i = 3..N-2, so
#   the interval of rho_max in eq. para:rhomax is empty. We opt into rho_max = rho_opt + 0.05,
#   outside Theorem theorem's hypotheses; satisfaction then rests on simulation + STL monitor.
#
# Where this spec departs from the paper's text is listed under scenario.departures: check
# prints each entry as a note and the report shows it.
scenario:
  name: rooms
  description: Sec. V-A - circular building, N rooms, odd/even clusters
  departures:
    - paper: roomi
      note: "neighbouring rooms exchange heat with d = 0.8 alpha (the per-room model, eq. roomi), while the
        paper's global matrix A of eq. room has alpha off the diagonal; the spec follows eq. roomi"
    - paper: room
      note: "the heater valve nu_i is stated in [0, 1], but the controller of eq. controller ignores the
        bound and the spec leaves nu_i unbounded (it goes below 0 and above 1 at N = 1000); clipping it
        (options.simulation.saturation) is outside Theorem theorem"
    - paper: "sec: case"
      note: "N must be even: the tasks phi_i read room i+2 around the ring, so an odd N joins the odd and
        even rooms into one cluster instead of the paper's two"

parameters:
  N: 1000
  alpha: 0.05       # heat exchange between neighbouring rooms
  alpha_e: 0.008    # ... with the environment
  alpha_h: 0.12     # ... with the heater
  T_e: -20          # environment temperature [deg C]
  T_h: 55           # heater temperature [deg C]

requires: ["N >= 5"]   # the tasks name rooms 1, 2, N-1, N and i+2 for i = 3..N-2

options:
  smoothing: 0.05
  funnel: {relax_rho_max: 0.05}

agents:
  - name: room
    ids: 1..N
    ring: true
    state: {T: 1}
    dynamics: {model: thermal_room}          # alpha, alpha_e, alpha_h, T_e, T_h from parameters
    coupling: {terms: {T: "0.8*alpha*(T[i-1] + T[i+1])"}}
    initial:
      - {for: 1, T: 20}
      - {for: 2, T: 25.5}
      - {for: "3..N by 2", T: 21}
      - {for: "4..N by 2", T: 27}
    communicates_with: ["i+2"]               # room i talks to room i+2 (and so i-2), around the ring
    tasks:
      - for: 1
        task: "F[0,5] G[10,20] (|T[1] - T[N-1]| <= 2) and (|T[1] - T[3]| <= 2) and (|T[1] - 23| <= 0.5)"
      - for: 2
        task: "F[0,5] G[10,20] (|T[2] - T[N]| <= 2) and (|T[2] - T[4]| <= 2) and (|T[2] - 29| <= 0.5)"
      - for: "3..N-2"
        task: "F[0,5] G[10,20] (|T[i] - T[i+2]| <= 2)"
      - for: N-1
        task: "F[0,25] (|T[N-1] - 23| <= 0.5)"
      - for: N
        task: "F[0,25] (|T[N] - 29| <= 0.5)"

report:
  focus: [1, 2, N-1, N]      # the rooms of Figs. fig:room_temperature and fig:room

# stlagc sweep specs/rooms.yaml --out DIR: the paper's own input constraint and a model mismatch.
# The paper's valve is a fraction, nu in [0, 1], which its controller ignores: every sample
# saturates the input to [0, 1]. The plant's heat exchange between rooms, alpha (in both the
# room dynamics a = -2 alpha - ... and the coupling 0.8 alpha (T[i-1] + T[i+1])), is within
# +-20 % of the nominal 0.05; the controller keeps the nominal alpha, funnels and gains.
# The nominal run (stlagc simulate specs/rooms.yaml) ignores this section.
sweep:
  samples: 40        # about 20 s each at N = 1000: the saturated valve makes the BDF take ~10x the steps
  seed: 5
  plant:
    alpha: {relative: 0.2}
  saturation: [0, 1]
  falsify: {budget: 12, objective: robustness}
