# One size estimate before allocation: 10^12 rooms cannot fit in memory.
scenario: {name: too_large}
parameters: {N: 1000000000000}
agents:
  - name: a
    ids: 1..N   # E:10 too-large
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (x[i] >= 1)"
