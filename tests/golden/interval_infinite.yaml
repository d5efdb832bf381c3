# 1e400 overflows a float: the literal is refused where it is written (it would make an infinite bound).
scenario: {name: interval_infinite}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,1e400] (abs(x[1] - 3) <= 1)"   # E:16 non-finite
