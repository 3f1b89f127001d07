# Learning the hopping robot (section III-A): the paper's settings (Tables I, II).
format: symrl.learn/1
name: hopper
plant: hopper
topic: /measurement
layout: {outputs: [y1, y2], ny: 2, nu: 1}   # xi = [y1_k, y1_k-1, y2_k, y2_k-1]
min_rows: 100
subsample: 3000              # a random 3000 of the 15000 samples
split: {train_fraction: 0.6666666666666666, seed: 0}
seed: 0
model:                       # Table I
  functions: [mul, add, sub, square, cube, bent_identity]
  population_size: 500
  n_epochs: 30
  epoch_length: 1000
  max_depth: 7
  n_features: 10
  n_runs: 30
value:                       # Table II, section III-A3
  functions: [mul, add, sub, square, cube, bent_identity]
  population_size: 500
  generations_per_iteration: 500
  max_depth: 7
  n_features: 10
  n_runs: 30
  n_iterations: 100
  gamma: 0.999
actions: [-200, -100, 0, 100, 200]
reward: {type: quadratic_tracking, output: y2, reference: 2.0}   # eq. 12
selection:
  initial_outputs: [[1.2, 0.2]]
  horizon: 1000              # steps (2 s)
physical_check:              # keeps hopping for 10 s on the physical model
  initial_states: [[1.2, 0.0, 0.2, 0.0], [1.0, 0.0, 0.0, 0.0]]
  duration_s: 10.0
presets:
  small:                     # the paper's learners on a small budget: about 1.5 minutes on 2 cores; its foot model depends on the CPU (docs/benchmarks/conditioning.md)
    model: {n_runs: 4}
    value: {n_runs: 8, n_iterations: 30}
  contact:                   # beyond the paper (docs/design/model-learners.md): lags from the data, the foot's floor
    layout: {ny: auto, nu: auto, max_lag: 3}
    model: {bounds: {y2: [0.0, null]}, degree: 3, n_runs: 8}
    value: {n_runs: 8, n_iterations: 30}
  story:                     # the CI's hopper story (tests/test_hopper_story.py), beyond the paper: about 1.5 minutes on 2 cores
    layout: {ny: 2, nu: 2}   # the lags the contact preset's screen chooses
    model: {method: least_squares, bounds: {y2: [0.0, null]}, degree: 3}   # least squares, no search: the same model on any CPU, up to rounding
    value: {start: baseline, n_runs: 48, n_iterations: 0}   # each run's V: fitted to eq. (13)'s returns (docs/design/value-iteration.md)
    selection: {initial_outputs: [[1.2, 0.2], [1.0, 0.0]], horizon: 5000}   # both of the paper's starts, over the judge's 10 s
  tiny:
    model: {population_size: 100, n_epochs: 2, epoch_length: 100, n_runs: 2}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 2, n_iterations: 4}
    selection: {horizon: 100}
