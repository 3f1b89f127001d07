# The rig's swing-up excitation (issue 15): the pendulum protocol with the action set cut to [-3, 3] V,
# which cannot lift the rig's pendulum straight up (K/R 3 V = 0.0169 N m against m g l = 0.026 N m for the
# emulator's m x1.15), then inputs held for 1 s, whose long pushes pump the swing. No reset: hardware cannot
# be teleported, so the free runs from beside the upright of protocol_arm_swingup.yaml are left out (on the
# arm they did not measurably help: docs/design/swing-up.md). 1100 samples, 55 s.
format: symrl.protocol/1
name: pendulum_swingup
plant: pendulum
seed: 1
actions: [-3, -2, -1, 0, 1, 2, 3]
segments:
  - type: random_every_step
    duration_s: 30.0
    reset: none
  - type: random_held
    duration_s: 25.0
    hold: 20
    reset: none
