# A platoon talks to the vehicle ahead, but the last one has none: without 'ring: true'
# or 'chain: true' the rule names agent 4, which does not exist.
scenario: {name: open_chain}
agents:
  - name: car
    ids: 1..3
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    communicates_with: ["i+1"]   # E:25 index-out-of-range
    task: "F[0,10] (x[i] >= 1)"
