# A scenario states the parameter values it was written for; --set N=4 breaks it.
# SET: N=4
scenario: {name: unmet_requirement}
parameters: {N: 10}
requires: ["N >= 5"]   # E:12 unmet-requirement
agents:
  - name: a
    ids: 1..N
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[i] >= 1)"
