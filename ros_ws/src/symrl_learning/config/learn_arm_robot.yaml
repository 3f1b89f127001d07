# The arm behind a ros2_control robot (ros2 run symrl_demos robot; docs/howto/ros2-control.md): 30 s of
# protocol_arm_robot.yaml through joint_bridge, no resets, to pi/4. The settings are learn_pendulum.yaml's
# (the rig's task: the same actions, Ts and reward) but for the plant, the angle and the input delay:
# - angles: [alpha]: without resets the arm turns over the top again and again under random inputs
#   (measured: 30 s of it reached -8.6 to 39.6 rad), so the V-function sees the angle through its period
#   and pi/4 + 2 pi n counts as reached, as on a continuous joint;
# - no input delay: the bridge forwards a command within about 2 ms and the robot applies it at its
#   next update (at most 10 ms at 100 Hz), a fraction of Ts = 50 ms, not a whole sample.
format: symrl.learn/1
name: arm_robot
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
  demo:                      # symrl_demos robot's default and the CI's (tests/test_robot_story.py): learn_pendulum.yaml's demo
    model: {method: least_squares, degree: 1, functions: [sin, cos]}
    value: {population_size: 200, generations_per_iteration: 50, n_runs: 16, n_iterations: 8}
    selection: {horizon: 400}
  small:                     # all SNGP
    model: {n_epochs: 10, n_runs: 4}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 8, n_iterations: 8}
    selection: {horizon: 400}
  tiny:                      # plumbing only
    model: {population_size: 100, n_epochs: 2, epoch_length: 100, n_runs: 2}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 2, n_iterations: 4}
    selection: {horizon: 40}
