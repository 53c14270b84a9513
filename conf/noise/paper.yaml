# @package data.noise
# The paper's training noise (section 4.1): Gaussian 0.1/0.2/0.3 mean edge lengths along the
# normal, impulsive noise on 10/20/30 % of the vertices. Table 2-3 reproductions use this one.
_target_: hypermd.data.sources.NoiseProtocol
gaussian_levels: [0.1, 0.2, 0.3]     # sigma in mean edge lengths
impulsive_fractions: [0.1, 0.2, 0.3] # share of displaced vertices (sigma = the same share of the mean edge)
copies: 1                            # noisy copies per level
direction: normal
seed: 0
