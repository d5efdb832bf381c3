# f_i of eq. eqn:subsys reads x_i only; agent 2's state belongs under 'coupling'.
scenario: {name: coupling_in_f}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics:
      model: expression   # E:7 coupling-in-f
      f: {x: "-x[1] + 0.1*x[2]"}
      g: [[1]]
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
  - name: b
    ids: 2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[2] - 3) <= 1)"
