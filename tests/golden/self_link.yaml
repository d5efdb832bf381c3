# A communication link from an agent to itself.
scenario: {name: self_link}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[1] >= 1)"
communication:
  - [1, 1]   # E:5 self-link
