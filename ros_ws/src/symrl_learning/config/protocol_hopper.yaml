# The paper's hopper protocol (section III-A2): 3 x 5000 samples (30 s at Ts 2 ms).
format: symrl.protocol/1
name: hopper_paper
plant: hopper
seed: 1
segments:
  - type: random_every_step   # random stiffness changed every step
    steps: 5000
  - type: random_held         # random stiffness held 100 steps
    steps: 5000
    hold: 100
  - type: heuristic           # eq. (13): keeps the robot jumping
    name: hopper_eq13
    steps: 5000
