# A task without G or F has no time at which it must hold.
scenario: {name: fragment_no_temporal}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "abs(x[1] - 3) <= 1"   # E:12 fragment-no-temporal
