# Two disjoint discs: rho_opt <= 0.
scenario: {name: unsatisfiable}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[1] - [0, 0]) <= 1 and norm(x[1] - [5, 0]) <= 1)"   # E: unsatisfiable
