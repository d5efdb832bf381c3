# yaml-language-server: $schema=../stlagc_cli/language/scenario.schema.json
# Example eg2 of the paper (Sec. III-A, Fig. fig:toynet): three agents, two clusters.
#
#   phi_1 = G[0,10] (||x_1 - x_2|| <= 3)        collaborative: agent 1 reads agent 2
#   phi_2 = F[5,10] (||x_2 - [50,20]|| <= 5)    non-collaborative
#   phi_3 = G[0,10] (||x_3 - [20,80]|| <= 10)   non-collaborative
#
# The task dependency graph has the single edge 1 -> 2, so the maximal dependency
# clusters are I_1 = {1, 2} and I_2 = {3}.
#
# The paper leaves the dynamics, the initial states and the coupling of Fig. fig:toynet
# unspecified. We choose (and say so): planar single integrators x_dot = u + h(w); a
# weak coupling from agent 2 into agent 3 (the dotted arrow between the clusters), so the
# cluster interconnection graph {1,2} -> {3} is acyclic and Theorem thm:main_dag applies;
# initial states that satisfy the G[0,10] tasks at t = 0, as those tasks require.
scenario:
  name: example1
  description: Example eg2 of the paper - three agents, clusters {1,2} and {3}

parameters:
  k: 0.001          # strength of the coupling 2 -> 3 (our choice)

agents:
  - name: pair      # agents 1 and 2, cluster I_1
    ids: 1..2
    state: {x: 2}
    position: x
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: [40, 10]}
      - {for: 2, x: [41, 11]}
    tasks:
      - {for: 1, task: "G[0,10] (norm(x[1] - x[2]) <= 3)"}
      - {for: 2, task: "F[5,10] (norm(x[2] - [50, 20]) <= 5)"}

  - name: loner     # agent 3, cluster I_2
    ids: 3
    state: {x: 2}
    position: x
    dynamics: {model: single_integrator}
    coupling:
      terms: {x: "k*(x[2] - x[3])"}     # agent 2's state enters agent 3's dynamics
    initial: {x: [22, 76]}
    task: "G[0,10] (norm(x[3] - [20, 80]) <= 10)"

communication:
  - [1, 2]
