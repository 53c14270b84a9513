# The paper's protocol: the clean test meshes with Gaussian noise at `levels` (0.1/0.2/0.3), and the
# published noisy/clean pairs.
synthetic:
  clean: ${meshes_root}/test/clean
published:
  clean: ${meshes_root}/test/clean
  noisy: ${meshes_root}/test/noisy
