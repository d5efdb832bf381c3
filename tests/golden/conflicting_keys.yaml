# One family, both 'task' and 'tasks'.
scenario: {name: conflicting_keys}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"
    tasks:   # E:5 conflicting-keys
      - {for: 1, task: "F[0,10] (abs(x[1] - 3) <= 1)"}
