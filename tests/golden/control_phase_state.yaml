# A control phase is an expression of i and the parameters: it cannot read a state.
scenario: {name: control_phase_state}
agents:
  - name: a
    ids: 1..2
    state: {x: 2}
    dynamics: {model: single_integrator}
    control: {period: 0.1, phase: "x[i][1]"}          # E: state-not-allowed
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[i] - [1, 1]) <= 0.5)"
