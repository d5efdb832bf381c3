# One limit per input component: a planar single integrator has two.
scenario: {name: bad_input_limits}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    inputs: {lower: [-1], upper: [1, 1]}    # E: bad-input-limits
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[1] - [1, 1]) <= 0.5)"
