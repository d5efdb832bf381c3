# A deployment that changes the number of agents: the plant would not be the controller's team.
scenario: {name: deployment_shaping_parameter}
parameters: {N: 3, k: 0.5}
agents:
  - name: a
    ids: 1..N
    state: {x: 1}
    dynamics: {model: single_integrator}
    initial: {x: 0}
    task: "F[0,10] (abs(x[i] - 3) <= 1)"
deployment:
  parameters: {N: 5, k: 0.6}   # E:16 shaping-parameter
