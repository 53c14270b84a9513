# The paper's test sets and the high-noise ones.
defaults:
  - paper
  - high_noise
