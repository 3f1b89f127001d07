# The arm with a weak actuator (|u| <= 3 V, which cannot lift it straight to the upright), for the swing-up:
# the paper's three parts with the action set cut to [-3, 3] V, then free runs from beside the upright, so
# that the data hold samples where the policy must balance (random inputs under 3 V rarely go there).
# 1612 samples in all (the paper's arm protocol: 1900).
format: symrl.protocol/1
name: arm_swingup
plant: arm
seed: 1
actions: [-3, -2, -1, 0, 1, 2, 3]
segments:
  - type: random_every_step   # 600 samples, u changed every step
    steps: 600
  - type: random_held         # 500 samples, u held 20 steps: long pushes pump the swing
    steps: 500
    hold: 20
  - type: free_runs           # 10 runs of 2.5 s under u = 0 from around the circle
    duration_s: 2.5
    u: 0.0
    initial_states:
      - [0.785398163397448, 0.0]   # 2 pi/8
      - [1.570796326794897, 0.0]   # 4 pi/8
      - [2.356194490192345, 0.0]   # 6 pi/8
      - [3.926990816987241, 0.0]   # 10 pi/8
      - [4.71238898038469, 0.0]    # 12 pi/8
      - [5.497787143782138, 0.0]   # 14 pi/8
      - [3.04159265358979, 0.0]    # pi - 0.1: falls away from the upright
      - [3.24159265358979, 0.0]    # pi + 0.1
      - [3.141592653589793, 1.5]   # over the top, slowly, each way
      - [3.141592653589793, -1.5]
