# The same task as empty_funnel.yaml, with the documented relaxation opted into.
scenario: {name: relaxed}
options:
  funnel: {relax_rho_max: 0.05}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1]) <= 1)"   # W: funnel-relaxed
