# The cart-pole (issue 26): swing the pole up from hanging (theta = 0) to the upright (theta = pi) and
# balance it there, the cart kept near the centre of its +-1.5 m track. Two outputs, x (m) and theta (an
# angle): xi = [x_k, x_k-1, x_k-2, theta_k, theta_k-1, theta_k-2, u_k-1], one model per output. Data:
# protocol_cartpole.yaml.
format: symrl.learn/1
name: cartpole
plant: cartpole
topic: /measurement
# ny 3: with two lags (ny 2) the demo preset's theta model, run free for 0.5 s from beside the upright,
# was off by 0.16 rad (median of 30 runs under random forces), with three 0.05 rad; a sampling MPC planning
# on the model kept the pole upright 7 % and 60 % of the time (docs/design/cartpole.md). ny 3, nu 3 diverged.
layout: {outputs: [x, theta], ny: 3, nu: 2}
angles: [theta]
min_rows: 100
split: {train_fraction: 0.6666666666666666, seed: 0}
seed: 0
model:
  functions: [mul, add, sub, sin, cos]
  population_size: 500
  n_epochs: 30
  epoch_length: 1000
  max_depth: 7
  n_features: 10
  n_runs: 30
  bounds: {x: [-1.5, 1.5]}   # the track's end stops: the cart's model never predicts it past them
  # Rows at or next to a stop left out: the inelastic stop is no smooth map (with one closed-loop batch of
  # runs that hit it, theta's validation RMSE went from 2.0e-3 to 3.0e-2 with them, 7.2e-3 without).
  domain: {x: [-1.45, 1.45]}
value:
  functions: [mul, add, sub, square, cube, bent_identity]
  population_size: 500
  generations_per_iteration: 500
  max_depth: 7
  n_features: 10
  n_runs: 30
  n_iterations: 200
  # 0.95 (the returns' horizon about 90 steps, 4.5 s): at the demo preset, seed 0, the selected V returned
  # -457.7 on its model (0.99: -691.8, its best V from the first iteration) and its policy kept the pole
  # upright 24 % of the time on the plant from 8 of PILCO's starts (0.99: 8 %) (docs/design/cartpole.md).
  gamma: 0.95
  max_cancellation: 1000
actions: [-10, -6, -3, -1, 0, 1, 3, 6, 10]
reward:
  type: quadratic
  terms:
    - {output: theta, reference: 3.141592653589793, weight: 1.0}
    - {output: x, reference: 0.0, weight: 2.0}   # the cart near the centre: with 0.5 the MPC reference rides into the stops
selection:
  initial_outputs: [[0.0, 0.0], [0.1, 0.1], [-0.1, -0.1], [0.0, 0.2], [0.0, -0.2]]
  horizon: 200               # 10 s
  check_top: 20
physical_check:              # PILCO's test: swing up within 4 s, then within 0.2 rad to 10 s, the cart on its track
  initial_states: [[0.0, 0.0, 0.0, 0.0], [0.1, 0.0, 0.1, 0.0], [-0.1, 0.0, -0.1, 0.0], [0.0, 0.0, 0.2, 0.0], [0.0, 0.0, -0.2, 0.0]]
  duration_s: 10.0
  tolerance: 0.2
  reach_within_s: 4.0
  start_at_rest: true
presets:
  demo:
    model: {n_runs: 8}
    value: {n_runs: 16, n_iterations: 100}
  small:
    model: {n_epochs: 10, n_runs: 4}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 8, n_iterations: 8}
  tiny:
    model: {population_size: 100, n_epochs: 2, epoch_length: 100, n_runs: 2}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 2, n_iterations: 4}
    selection: {horizon: 40}
