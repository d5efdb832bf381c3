# A misspelt key ('dynamic' for 'dynamics') is rejected, not ignored.
scenario: {name: unknown_key}
agents:
  - name: a
    ids: 1
    state: {x: 2}
    dynamics: {model: single_integrator}
    initial: {x: [0, 0]}
    task: "F[0,10] (norm(x[1] - [1, 1]) <= 1)"
    taks: "G[0,10] true"   # E:5 unknown-key
