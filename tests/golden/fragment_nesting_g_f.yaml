# G F (G with F inside) is outside the fragment.
scenario: {name: fragment_nesting_g_f}
agents:
  - name: a
    ids: 1
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "G[0,10] F[0,2] (abs(x[1]) <= 1)"   # E: fragment-nesting
