# An equality has no positive robustness.
scenario: {name: fragment_equality}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[1] == 3)"   # E:26 fragment-equality
