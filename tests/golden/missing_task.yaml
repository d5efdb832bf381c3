# Every agent needs a task.
scenario: {name: missing_task}
agents:
  - name: a   # E:5 missing-task
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
