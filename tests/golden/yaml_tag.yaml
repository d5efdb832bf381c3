# Explicit YAML tags are refused: a scenario is plain data, and no tag ever runs anything.
scenario: {name: yaml_tag}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: !!python/name:os.system }   # E:18 yaml-tag
    task: "F[0,10] (x[1] >= 1)"
