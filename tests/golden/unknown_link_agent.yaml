# A communication link names agent 9, which does not exist.
scenario: {name: unknown_link_agent}
agents:
  - name: a
    ids: 1..2
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[i] - [1, 1]) <= 1)"
communication:
  - [1, 9]   # E: unknown-agent
