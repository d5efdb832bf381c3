# The verdict between the samples (tests/test_refined_verdict.py, README "The verdict between
# the samples"): specs/example1.yaml pushed by a 1 Hz sinusoid of amplitude 2 on every
# position (a deployment), sampled 1 s apart (resolution: 1.0), so every sample sees the push
# at the same phase. Agent 3's G[0,10] dips to 4.961 at t = 0.334, between the samples t = 0
# and t = 1; its sampled robustness is the 5.528 of t = 0. A 0.01 s resolution sees the dip;
# the refined verdict of the coarse run finds it.
scenario:
  name: push
  description: example1 pushed by a 1 Hz sinusoid, sampled 1 s apart (refinement known answer)

options:
  simulation:
    resolution: 1.0

parameters:
  k: 0.001

agents:
  - name: pair
    ids: 1..2
    state: {x: 2}
    position: x
    dynamics: {model: single_integrator}
    initial:
      - {for: 1, x: [40, 10]}
      - {for: 2, x: [41, 11]}
    tasks:
      - {for: 1, task: "G[0,10] (norm(x[1] - x[2]) <= 3)"}
      - {for: 2, task: "F[5,10] (norm(x[2] - [50, 20]) <= 5)"}

  - name: loner
    ids: 3
    state: {x: 2}
    position: x
    dynamics: {model: single_integrator}
    coupling:
      terms: {x: "k*(x[2] - x[3])"}
    initial: {x: [22, 76]}
    task: "G[0,10] (norm(x[3] - [20, 80]) <= 10)"

communication:
  - [1, 2]

deployment:
  disturbance: {state: x, bound: 2.0, kind: sinusoid, period: 1.0, seed: 0, sample: 0}
