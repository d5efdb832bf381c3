# An agent index is one number per agent, not a vector.
scenario: {name: bad_index}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    communicates_with: ["[1, 2]"]   # E:26 bad-index
    task: "F[0,10] (abs(x[i] - 3) <= 1)"
