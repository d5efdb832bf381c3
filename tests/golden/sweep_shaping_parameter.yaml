# A campaign that samples the number of agents: the plant would not be the controller's team.
scenario: {name: sweep_shaping_parameter}
parameters: {N: 3, k: 0.5}
agents:
  - name: a
    ids: 1..N
    state: {x: 1}
    dynamics: {model: single_integrator}
    coupling: {terms: {x: "-k*x"}}
    initial: {x: 0}
    task: "F[0,10] (abs(x[i] - 1) <= 1)"
sweep:
  samples: 4
  plant:
    k: {relative: 0.1}
    N: {uniform: [2, 4]}            # E:5 shaping-parameter
