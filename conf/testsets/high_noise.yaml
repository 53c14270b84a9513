# The field's noise range beyond the paper's: the clean test meshes with Gaussian noise of 0.5 and 0.7
# mean edge lengths, and impulsive noise on 50 % of the vertices (GCN-Denoiser's and GNF's published
# inputs go to Gaussian 0.7 and impulsive 60 %).
high_gaussian:
  clean: ${meshes_root}/test/clean
  levels: [0.5, 0.7]
high_impulsive:
  clean: ${meshes_root}/test/clean
  levels: [0.5]
  noise: impulsive
