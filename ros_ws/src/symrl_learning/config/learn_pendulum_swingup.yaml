# The rig's swing-up (issue 15): learn_arm_swingup.yaml on the pendulum rig, [-3, 3] V to the upright
# alpha = pi, from protocol_pendulum_swingup.yaml (no resets). The emulator's pendulum is the arm with 15 %
# more mass and 20 % more Coulomb friction, so 3 V (0.0169 N m) is further still from lifting it straight
# up (m g l = 0.026 N m). The settings are learn_arm_swingup.yaml's but for the plant, the input delay,
# the physical check (the rig has no simulation model; symrl_demos rig judges its live runs by the same
# criterion: within 10 s, and stay within 0.1 rad), selection.check_top (the rig's figures in docs/benchmarks/swingup.md were
# measured without it, 18 of 18 starts in three seeds after three online batches, whose relearns have the
# acceptance rule's starts check) and the presets.
format: symrl.learn/1
name: pendulum_swingup
plant: pendulum
topic: /measurement
layout: {outputs: [alpha], ny: 2, nu: 2}   # xi = [alpha_k, alpha_k-1, u_k-1]
angles: [alpha]
# The rig applies a set-point one sample after it arrives (learn_pendulum.yaml).
input_delay: 1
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
presets:
  demo:                      # the model of learn_pendulum.yaml's demo (least squares on the columns, sin and
    # cos) with the Coulomb friction term; value iteration 8 x 100 (learn_arm_swingup.yaml's demo has 16
    # runs since 2026-12-20; the rig's figures in docs/benchmarks/swingup.md were measured with these 8)
    model: {method: least_squares, degree: 1, functions: [sin, cos], features: ["sign(alpha[k] - alpha[k-1])"]}
    value: {n_runs: 8, n_iterations: 100}
  small:
    model: {method: least_squares, degree: 1, functions: [sin, cos], features: ["sign(alpha[k] - alpha[k-1])"]}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 8, n_iterations: 8}
