# A mapping used as a key ('? {x: 1}') is not plain data.
scenario: {name: yaml_key}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {? {x: 1} : 0}   # E:17 yaml-key
    task: "F[0,10] (x[1] >= 1)"
