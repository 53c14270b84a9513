# Control for Table 3 (not in the paper): N_D whose M_NI (one candidate, started from stage 1's) trains on in
# stage 2 on the cached M_FE features, with no category candidates and no N_M. Compared with hyper_md at the
# same head budget (stages.stage2.epochs = hyper_md's stage-2 + stage-3 epochs), it tells what the candidates
# and the hypernetwork add beyond more training of the head.
defaults:
  - hyper_md
  - _self_

name: gcn_denoiser_head_retrained
