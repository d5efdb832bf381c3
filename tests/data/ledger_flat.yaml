# Hypotheses ledger, cause flat-along-run (tests/test_ledger.py): Assumption assmprho2 (ii)
# asks d rho_i/d x_i != 0. For a concave robustness the whole gradient vanishes only at the
# optimum, but a collaborative task's gradient in the agent's OWN state can vanish below it:
# agent 1's task is the conjunction (x_1 <= 5) and (x_2 <= 1). Its own state enters only
# the first literal, and the soft-min (eta = 10) puts a weight exp(-10 (P_1 - P_2)) on it: with
# P_1 = 5 - x_1 = 5 and P_2 = 1 - x_2 = 1 at the start that is exp(-40) ~ 4e-18 (and no more
# than exp(-25) once agent 2 reaches x_2 <= -0.5), so
# |d rho_1/d x_1| <= 1e-12 |d rho_1/d x| while rho_1 ~ 1 < rho_opt: agent 1 cannot move its
# own robustness (its input is 0) until agent 2 has done the work.
scenario:
  name: flat
  description: a collaborative conjunction whose own literal the soft-min ignores
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: 0}
      - {for: 2, x: 0}
    tasks:
      - {for: 1, task: "G[0,4] ((x[1] <= 5) and (x[2] <= 1))"}
      - {for: 2, task: "F[0,4] (x[2] <= -0.5)"}
communication:
  - [1, 2]
