# inf and nan are refused where they are written (YAML's .inf / .nan).
scenario: {name: non_finite_value}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: .nan}   # E:18 non-finite
    task: "F[0,10] (x[1] >= 1)"
