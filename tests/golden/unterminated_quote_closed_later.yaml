# A quote left open is closed by the opening quote of a later string: the mistake is where it opened.
scenario: {name: unterminated_quote_closed_later}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    task: "F[0,10] (abs(x[1] - 3) <= 1)   # E:11 yaml-syntax
    initial: {x: 0}
    funnel: {rho_max: "0.5"}
