# A cascade of broken contracts (tests/test_contract_monitor.py): one agent's input is
# saturated so that it leaves its funnel, and the coupling carries the failure into the next
# cluster, and from there into the one after.
#
#   agent 1 (cluster I_1): phi_1 = F[0,2] (1 - (x_1 - 8)^2 >= 0): reach x = 8 within 2 time
#       units from x = 0, i.e. at speed ~4; every input is clipped to [-1, 1]
#       (options.simulation.saturation), so it cannot: it leaves its funnel before t = 2.
#       It broke its own contract (its assumption is vacuous: nothing enters h_1).
#   agent 2 (cluster I_2): phi_2 = G[0,12] (1 - x_2^2 >= 0): stay in [-1, 1]; its dynamics
#       x_2' = u_2 + c x_1 are pushed by agent 1. While x_1 < 1/c = 2 the input |u_2| <= 1
#       cancels the push; agent 1, running on at full speed past its exit, crosses x_1 = 2
#       only after t = 2, so agent 2 leaves its funnel later, its assumption (G_1) broken first.
#   agent 3 (cluster I_3): phi_3 = G[0,12] (1 - x_3^2 >= 0), x_3' = u_3 + c x_2: pushed out
#       after agent 2, in turn.
#
# No task reads another agent, so each agent is its own cluster and needs no link; the
# couplings 1 -> 2 -> 3 make the cluster graph a chain (acyclic: Theorem thm:main_dag). Only
# agent 1 needs a large input: the others start inside their targets.
#
# Run it with on_funnel_exit: continue (or --continue-past-exits) to see the cascade: with the
# default (stop) the run ends at agent 1's exit. Blame: 3 <- 2 <- 1, agent 1 broke its own.
scenario:
  name: cascade
  description: a saturated agent leaves its funnel and the couplings carry it into two more clusters

parameters:
  c: 0.5            # coupling strength (1/c = where u = +-1 can no longer cancel the push)

options:
  simulation:
    saturation: [-1, 1]
    on_funnel_exit: continue

agents:
  - name: runner
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,2] (1 - (x[1] - 8)^2 >= 0)"

  - name: pushed
    ids: 2..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    coupling:
      terms: {x: "c*x[i-1]"}     # agent i-1's state enters agent i's dynamics
    initial: {x: 0.3}            # inside [-1, 1], below rho_opt (the interval of rho_max is not empty)
    tasks:
      - {for: 2, task: "G[0,12] (1 - x[2]^2 >= 0)"}
      - {for: 3, task: "G[0,12] (1 - x[3]^2 >= 0)"}
