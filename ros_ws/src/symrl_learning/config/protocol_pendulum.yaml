# The paper's real-pendulum protocol (section III-C2): 30 s of random input
# among 11 levels evenly spaced over [-5, 5] V, changed every step (600 samples).
# Hardware cannot be teleported: no reset, the run starts where the rig is.
format: symrl.protocol/1
name: pendulum_paper
plant: pendulum
seed: 1
segments:
  - type: random_every_step
    duration_s: 30.0
    reset: none
