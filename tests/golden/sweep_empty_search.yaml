# A falsifier with nothing to search: every sampled value is fixed.
scenario: {name: sweep_empty_search}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
sweep:
  samples: 4
  initial:
    - {family: a, x: 0.5}
  falsify: {budget: 10}   # E:12 empty-search
