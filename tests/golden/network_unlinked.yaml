# Over a network the controller of agent 2 needs agent 3's state (agent 1's task reads
# both), but only links 1-2 and 1-3 exist.
scenario: {name: network_unlinked}
options:
  control: {period: 0.05}
agents:
  - name: a
    ids: 1..3
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: [0, 0]}
      - {for: 2, x: [1, 0]}
      - {for: 3, x: [0, 1]}
    tasks:
      - {for: 1, task: "G[0,10] (norm(x[1] - x[2]) <= 3) and (norm(x[1] - x[3]) <= 3)"}
      - {for: "2..3", task: "F[0,10] (norm(x[i] - [1, 1]) <= 2)"}
communication: [[1, 2], [1, 3]]
network: {delay: 0.01}     # E: bad-control
