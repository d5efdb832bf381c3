# Until is outside the fragment.
scenario: {name: fragment_until}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "(x[1] <= 1) U[0,10] (x[1] >= 1)"   # E: fragment-until
