# An agent 5e-4 from its target: rho(x0) = 0.1995 of rho_opt = 0.2, so rho_max - rho(x0) is
# at most 5e-4. Under policy: fraction its input at t = 0+ was 13,681; policy: bounded caps it
# at max_initial_input = 50 with a narrow funnel, and the check warns either way.
scenario: {name: small_headroom}
agents:
  - name: a
    ids: 1..2
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: 1.0005}
      - {for: 2, x: 0}
    task: "F[0,10] G[0,5] (abs(x[i] - 1) <= 0.2)"    # W: small-headroom
