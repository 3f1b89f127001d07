# Learning the real inverted pendulum (section III-C): data from the rig only;
# 600 samples, 400 train / 200 validation, the arm's SNGP settings.
format: symrl.learn/1
name: pendulum
plant: pendulum
topic: /measurement
layout: {outputs: [alpha], ny: 2, nu: 2}   # xi = [alpha_k, alpha_k-1, u_k-1]
# Not in the paper: the rig applies a set-point one sample after it arrives
# (the emulator's default --delay-samples 1; set this to your rig's delay).
# The model is fitted on u_applied, so it stays causal; the policy decides at
# the regressor it predicts one step ahead through the input already on the way.
input_delay: 1
min_rows: 100
split: {train_fraction: 0.6666666666666666, seed: 0}
seed: 0
model:                       # Table I
  functions: [mul, add, sub, sin, cos, sign]
  population_size: 500
  n_epochs: 30
  epoch_length: 1000         # 30 x 1000 = 30000 generations
  max_depth: 7
  n_features: 10
  n_runs: 30
value:                       # Table II, section III-B3
  functions: [mul, add, sub, square, cube, bent_identity]
  population_size: 500
  generations_per_iteration: 500
  max_depth: 7
  n_features: 10
  n_runs: 30
  n_iterations: 200
  gamma: 0.99
actions: [-5, -4, -3, -2, -1, 0, 1, 2, 3, 4, 5]
reward: {type: quadratic_tracking, output: alpha, reference: 0.7853981633974483}   # eq. 15
selection:                   # 16 initial angles evenly around the circle, at rest
  initial_outputs: [[0.0], [0.392699081698724], [0.785398163397448], [1.178097245096172], [1.570796326794897], [1.963495408493621], [2.356194490192345], [2.748893571891069], [3.141592653589793], [3.534291735288517], [3.926990816987241], [4.319689898685965], [4.71238898038469], [5.105088062083414], [5.497787143782138], [5.890486225480862]]
  horizon: 100
presets:
  demo:                      # the rig workflow's default and the CI's (tests/test_rig_workflow.py): about 15 s of learning on 2 cores
    # Least squares, no search: the model depends on the recording only, not on the CPU (the small preset's SNGP
    # model took another path on another CPU, and its policy settled in 4-6 s or not at all; the earlier demo
    # preset, SNGP with 4 runs, reached 17 and 15 of 18 starts). Its library is the columns, sin and cos of each;
    # value iteration stays SNGP, 16 runs, so a recording whose first runs give only slow policies still has a
    # good V among them.
    model: {method: least_squares, degree: 1, functions: [sin, cos]}
    value: {population_size: 200, generations_per_iteration: 50, n_runs: 16, n_iterations: 8}
    selection: {horizon: 400}
  small:                     # about 15 s of learning on 2 cores, all SNGP
    model: {n_epochs: 10, n_runs: 4}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 8, n_iterations: 8}
    selection: {horizon: 400}
  tiny:                      # plumbing only (CI)
    model: {population_size: 100, n_epochs: 2, epoch_length: 100, n_runs: 2}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 2, n_iterations: 4}
    selection: {horizon: 40}
