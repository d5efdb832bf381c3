# A key given twice is an error at its second occurrence (YAML would keep the last silently).
scenario: {name: duplicate_key}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0, x: 5}   # E:21 duplicate-key
    task: "F[0,10] (x[1] >= 1)"
