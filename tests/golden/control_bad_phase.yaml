# A control phase lies inside the first period; a delay needs a period.
scenario: {name: control_bad_phase}
agents:
  - name: b
    ids: 3..4
    state: {x: 2}
    dynamics: {model: single_integrator}
    control: {period: 0.1, phase: "0.05*i"}           # E: bad-control
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[i] - [1, 1]) <= 0.5)"
  - name: c
    ids: 5
    state: {x: 2}
    dynamics: {model: single_integrator}
    control: {delay: 0.01}                            # E: bad-control
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[5] - [1, 1]) <= 0.5)"
