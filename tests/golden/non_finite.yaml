# A constant that divides by zero is reported, not propagated as inf.
scenario: {name: non_finite}
parameters: {c: 0}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1/c)"   # E:38 non-finite
