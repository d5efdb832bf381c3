# Broken YAML: a flow mapping that is never closed.
scenario: {name: yaml_syntax}
agents:
  - name: a
    ids: 1
    state: {x: 2
    dynamics: {model: single_integrator}   # E:13 yaml-syntax
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[1] - [1, 1]) <= 1)"
