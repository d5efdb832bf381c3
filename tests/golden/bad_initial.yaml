# YAML's .inf is a number, but not a finite initial state.
scenario: {name: bad_initial}
agents:
  - name: a   # E:3 bad-initial
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: .inf}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
