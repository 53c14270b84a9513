# @package data.noise
# The field's noise range: Gaussian 0.1-0.7 mean edge lengths and impulsive noise on 10-60 % of
# the vertices, a grid of 0.1 steps (GCN-Denoiser's and GNF's published inputs use Gaussian 0.3,
# 0.6 and 0.7 and impulsive 50-60 %; scans reach past the paper's 0.3).
_target_: hypermd.data.sources.NoiseProtocol
gaussian_levels: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]
impulsive_fractions: [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
copies: 1
direction: normal
seed: 0
