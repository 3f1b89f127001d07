# The arm's swing-up (issue 15): a weak actuator, [-3, 3] V (K/R 3 V = 0.0169 N m against m g l = 0.0227 N m,
# so it cannot lift the arm straight up), to the upright alpha = pi, with the angle wrapped (pi and 3 pi are
# the same upright). Data: protocol_arm_swingup.yaml. Everything not said here is the paper's arm setting.
format: symrl.learn/1
name: arm_swingup
plant: arm
topic: /measurement
layout: {outputs: [alpha], ny: 2, nu: 2}   # xi = [alpha_k, alpha_k-1, u_k-1]
angles: [alpha]
min_rows: 100
split: {train_fraction: 0.6666666666666666, seed: 0}
seed: 0
model:                       # Table I
  functions: [mul, add, sub, sin, cos, sign]
  population_size: 500
  n_epochs: 30
  epoch_length: 1000
  max_depth: 7
  n_features: 10
  n_runs: 30
value:
  functions: [mul, add, sub, square, cube, bent_identity]
  population_size: 500
  generations_per_iteration: 500
  max_depth: 7
  n_features: 10
  n_runs: 30
  n_iterations: 200
  gamma: 0.99
  # V-functions whose terms cancel more than 1000-fold are refitted by the least ridge that brings them
  # under (sngp/search.py): such a V extrapolates wildly where the data are thin, near the upright. Measured
  # (demo preset, seeds 0-2): 16, 16, 16 of 16 starts at 1.09x, 1.04x, 1.15x the optimum's return with it;
  # 16, 14, 15 at 1.11x, 1.77x, 1.07x without.
  max_cancellation: 1000
actions: [-3, -2, -1, 0, 1, 2, 3]
reward: {type: quadratic_tracking, output: alpha, reference: 3.141592653589793}
selection:
  initial_outputs: [[0.392699081698724], [0.785398163397448], [1.178097245096172], [1.570796326794897], [1.963495408493621], [2.356194490192345], [2.748893571891069], [3.534291735288517], [3.926990816987241], [4.319689898685965], [4.71238898038469], [5.105088062083414], [5.497787143782138], [5.890486225480862], [0.0], [3.141592653589793]]
  horizon: 100
  # Of the 20 best V-functions by reward, select the one whose policy reaches the most of these starts on
  # the model by the physical check's criterion (within 10 s, then within 0.1 rad): a policy that circles
  # the upright just wider than the tolerance, or parks off it, loses little reward (docs/design/swing-up.md).
  check_top: 20
  # ... on each of the 3 best model runs, the policy planning on the best: a V that leans on where one model
  # is wrong fails on another. Demo preset, seeds 0-9 (2026-12-25): 16 of 16 starts on the plant in 8 of 10
  # seeds, against 6 of 10 judging on the best model alone (docs/benchmarks/swingup.md).
  models: 3
physical_check:
  initial_states: [[0.392699081698724, 0.0], [0.785398163397448, 0.0], [1.178097245096172, 0.0], [1.570796326794897, 0.0], [1.963495408493621, 0.0], [2.356194490192345, 0.0], [2.748893571891069, 0.0], [3.534291735288517, 0.0], [3.926990816987241, 0.0], [4.319689898685965, 0.0], [4.71238898038469, 0.0], [5.105088062083414, 0.0], [5.497787143782138, 0.0], [5.890486225480862, 0.0], [0.0, 0.0], [3.141592653589793, 0.0]]
  duration_s: 10.0
  tolerance: 0.1
  reach_within_s: 10.0       # the swing-up's criterion: reach the upright within 10 s and stay to the end
  start_at_rest: true        # every start is at rest: decide from its first sample, as selection assumes
presets:
  demo:
    model: {n_runs: 8}
    # 16 value-iteration runs: with 8 (2026-12-20), seed 0's best V that reached every start returned 1.26x
    # the optimum; with 16, 1.07x (docs/design/swing-up.md).
    value: {n_runs: 16, n_iterations: 100}
  small:
    model: {n_epochs: 10, n_runs: 4}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 8, n_iterations: 8}
