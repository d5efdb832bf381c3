# Staying out of a disc (norm >= 1) is convex, not concave.
scenario: {name: non_concave}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [2, 0]}
    task: "G[0,10] (norm(x[1] - [0, 0]) >= 1 and norm(x[1]) <= 5)"   # E:21 non-concave
