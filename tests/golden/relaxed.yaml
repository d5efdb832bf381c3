# The same task as empty_funnel.yaml, with the documented relaxation opted into.
# rho(x0) = rho_opt puts x0 at a maximiser of rho, where its gradient vanishes: a relaxed
# agent always also starts flat (flat-at-start), as the paper's rooms do.
scenario: {name: relaxed}
options:
  funnel: {relax_rho_max: 0.05}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[1]) <= 1)"   # W: funnel-relaxed  # W: flat-at-start
