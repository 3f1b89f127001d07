# A short arm protocol for starting from nothing (learning while controlling): the paper's
# three parts shrunk to 396 samples, about a fifth of its 1900 (scripts/demo.sh --online
# --from-nothing, benchmarks/bench_online.py --from-nothing).
format: symrl.protocol/1
name: arm_short
plant: arm
seed: 1
segments:
  - type: random_every_step   # 100 samples, u changed every step
    steps: 99
  - type: random_held         # 100 samples, u held 20 steps
    steps: 99
    hold: 20
  - type: free_runs           # 14 runs of 14 samples under u = 0 from alpha_0 = i pi/8, at rest
    steps: 13
    u: 0.0
    initial_states:
      - [0.392699081698724, 0.0]   # 1 pi/8
      - [0.785398163397448, 0.0]   # 2 pi/8
      - [1.178097245096172, 0.0]   # 3 pi/8
      - [1.570796326794897, 0.0]   # 4 pi/8
      - [1.963495408493621, 0.0]   # 5 pi/8
      - [2.356194490192345, 0.0]   # 6 pi/8
      - [2.748893571891069, 0.0]   # 7 pi/8
      - [3.534291735288517, 0.0]   # 9 pi/8
      - [3.926990816987241, 0.0]   # 10 pi/8
      - [4.319689898685965, 0.0]   # 11 pi/8
      - [4.71238898038469, 0.0]   # 12 pi/8
      - [5.105088062083414, 0.0]   # 13 pi/8
      - [5.497787143782138, 0.0]   # 14 pi/8
      - [5.890486225480862, 0.0]   # 15 pi/8
