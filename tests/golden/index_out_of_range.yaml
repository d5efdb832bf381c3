# A task rule selects id 5 of a family with ids 1..2.
scenario: {name: index_out_of_range}
agents:
  - name: a
    ids: 1..2
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    tasks:
      - {for: 1, task: "F[0,10] (norm(x[1] - [1, 1]) <= 1)"}
      - {for: 2, task: "F[0,10] (norm(x[2] - [1, 1]) <= 1)"}
      - {for: 5, task: "F[0,10] (norm(x[5] - [1, 1]) <= 1)"}   # E:15 index-out-of-range
