# An interval bound may use parameters and i, never a state.
scenario: {name: interval_state}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0, x[1]] (abs(x[1] - 3) <= 1)"   # E:17 state-not-allowed
