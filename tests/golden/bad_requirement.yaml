# A requirement compares two expressions of the parameters once.
scenario: {name: bad_requirement}
parameters: {N: 10}
requires: ["N"]   # E:12 bad-requirement
agents:
  - name: a
    ids: 1..N
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[i] >= 1)"
