# T is a scalar state: T[1] is all of it, and T[1][0] indexes nothing.
scenario: {name: component_of_scalar}
agents:
  - name: a
    ids: 1
    state: {T: 1}
    dynamics: {model: single_integrator}
    initial: {T: 0}
    task: "F[0,10] (T[1][0] >= 1)"   # E:26 component-of-scalar
