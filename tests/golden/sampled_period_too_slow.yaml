# A controller held for 2 s: above the slowest period the funnel tolerates (README "Funnels a
# sampled loop can hold"), so the held input may step the run out of its funnel.
scenario: {name: sampled_period_too_slow}
options:
  control: {period: 2.0}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1] - 3) <= 1)"    # W: sampled-period-too-slow
