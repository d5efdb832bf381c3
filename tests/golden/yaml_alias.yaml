# An alias inside the value it names would make a recursive structure.
scenario: {name: yaml_alias}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: &r {x: *r}   # E:21 yaml-alias
    task: "F[0,10] (x[1] >= 1)"
