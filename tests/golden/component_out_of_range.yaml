# p has two entries, p[1][0] and p[1][1] (0-based, as numpy): p[1][2] does not exist.
scenario: {name: component_out_of_range}
agents:
  - name: a
    ids: 1
    state: {p: 2}
    dynamics: {model: single_integrator}
    initial: {p: [0, 0]}
    task: "F[0,10] (p[1][0] >= 1) and (p[1][2] <= 2)"   # E:45 component-out-of-range
