# A control period must be positive; a loss is a probability.
scenario: {name: control_bad_values}
options:
  control: {period: -0.1}                  # E: out-of-range
agents:
  - name: a
    ids: 1..2
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[i] - [1, 1]) <= 0.5)"
communication: [[1, 2]]
network: {delay: 0.01, loss: 1.5}          # E: out-of-range
