# Learning the 1-DOF arm (section III-B): the paper's settings (Tables I, II).
format: symrl.learn/1
name: arm
plant: arm
topic: /measurement
layout: {outputs: [alpha], ny: 2, nu: 2}   # xi = [alpha_k, alpha_k-1, u_k-1]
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
  # Not in the paper: value iteration uses the training samples with both
  # angle lags in [-pi, 3pi] (the paper: all of them). Held inputs spin the arm
  # up to ~150 rad in the data, where the quadratic reward reaches -2e4 and
  # dominates the least-squares fit of V; measured here, this restriction took
  # the selected policy from 2-12 to 16 of 16 starts reached.
  domain: {alpha: [-3.141592653589793, 9.42477796076938]}
actions: [-5, -4, -3, -2, -1, 0, 1, 2, 3, 4, 5]
reward: {type: quadratic_tracking, output: alpha, reference: 0.7853981633974483}   # eq. 15
selection:                   # simulate every V on the symbolic model from these starts, at rest
  initial_outputs: [[0.392699081698724], [0.785398163397448], [1.178097245096172], [1.570796326794897], [1.963495408493621], [2.356194490192345], [2.748893571891069], [3.534291735288517], [3.926990816987241], [4.319689898685965], [4.71238898038469], [5.105088062083414], [5.497787143782138], [5.890486225480862], [0.0], [3.141592653589793]]
  horizon: 100               # steps (5 s); cumulative reward = mean over starts of the sum of rho
physical_check:              # the selected policy on the physical model (pure Python)
  initial_states: [[0.392699081698724, 0.0], [0.785398163397448, 0.0], [1.178097245096172, 0.0], [1.570796326794897, 0.0], [1.963495408493621, 0.0], [2.356194490192345, 0.0], [2.748893571891069, 0.0], [3.534291735288517, 0.0], [3.926990816987241, 0.0], [4.319689898685965, 0.0], [4.71238898038469, 0.0], [5.105088062083414, 0.0], [5.497787143782138, 0.0], [5.890486225480862, 0.0], [0.0, 0.0], [3.141592653589793, 0.0]]
  duration_s: 10.0           # reach within 5 s and stay: judged over 10 s
  tolerance: 0.1
presets:
  demo:                      # the default (README): about 2 minutes on 2 cores; 16/16 starts in 10 of 10 seeds (0-9, docs/benchmarks/pipeline.md)
    model: {n_runs: 8}
    value: {n_runs: 8, n_iterations: 100}
  small:                     # the CI's arm story: about 15 s of learning on 2 cores (figures: tests/test_arm_story.py)
    model: {n_epochs: 10, n_runs: 4}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 8, n_iterations: 8}
    selection: {horizon: 400}  # 20 s: a V whose policy settles off pi/4, or slowly, scores worse than in 5 s
  tiny:                      # plumbing only (CI)
    model: {population_size: 100, n_epochs: 2, epoch_length: 100, n_runs: 2}
    value: {population_size: 100, generations_per_iteration: 20, n_runs: 2, n_iterations: 4}
    selection: {horizon: 40}
