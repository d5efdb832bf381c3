# A value outside its field's range is [out-of-range], not [wrong-type].
scenario: {name: out_of_range}
options: {soft_min: -1}   # E:21 out-of-range
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[1] >= 1)"
