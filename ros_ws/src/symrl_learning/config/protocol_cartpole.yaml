# The cart-pole (issue 26): random forces with feedback that keeps the cart near the centre of its
# +-1.5 m track (random forces alone walk it into the end stops), held long enough to pump the pole,
# then short runs from around the upright under small random forces, so the data hold samples where the
# policy must balance (random forces from hanging never get there). 1048 samples (52 s at 20 Hz).
format: symrl.protocol/1
name: cartpole
plant: cartpole
seed: 1
segments:
  - type: random_held       # 300 samples, a new force every 3 steps
    steps: 300
    hold: 3
    centre: {output: x, gain: 10.0, damping: 5.0}
  - type: random_held       # 250 samples, a new force every 12 steps: about half the pole's swing period
    steps: 250
    hold: 12
    centre: {output: x, gain: 10.0, damping: 5.0}
  - type: random_every_step # 16 runs of 1.5 s from around the upright (within 0.3 rad, 1 rad/s), forces up to 3 N
    duration_s: 1.5
    values: [-3, -1, 0, 1, 3]
    centre: {output: x, gain: 10.0, damping: 5.0}
    initial_states:
      - [0.0, 0.0, 3.217, 0.99]
      - [0.0, 0.0, 3.38, 0.59]
      - [0.0, 0.0, 3.307, 0.24]
      - [0.0, 0.0, 2.977, 0.98]
      - [0.0, 0.0, 3.022, -0.57]
      - [0.0, 0.0, 3.366, -0.68]
      - [0.0, 0.0, 2.845, 0.23]
      - [0.0, 0.0, 3.334, -0.91]
      - [0.0, 0.0, 3.32, -0.93]
      - [0.0, 0.0, 3.122, 0.03]
      - [0.0, 0.0, 3.023, -0.07]
      - [0.0, 0.0, 3.009, 0.83]
      - [0.0, 0.0, 2.995, 0.26]
      - [0.0, 0.0, 3.109, 0.03]
      - [0.0, 0.0, 3.144, -0.01]
      - [0.0, 0.0, 3.174, -0.5]
