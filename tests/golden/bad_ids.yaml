# A family is one block of the state vector: its ids are one range.
scenario: {name: bad_ids}
agents:
  - name: a
    ids: "1, 3"   # E:10 bad-ids
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[i] - 3) <= 1)"
