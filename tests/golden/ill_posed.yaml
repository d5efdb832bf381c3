# |x_1 - x_2| <= 1 holds on an unbounded strip (Assumption assmprho1 (ii)).
scenario: {name: ill_posed}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: 0}
      - {for: 2, x: 4}
    tasks:
      - {for: 1, task: "F[0,10] (abs(x[1] - x[2]) <= 1)"}   # W:24 ill-posed
      - {for: 2, task: "G[0,10] true"}
communication: [[1, 2]]
