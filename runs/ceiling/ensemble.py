"""Is a mean of several nets' first-pass normals better than each? Held-out training cases only.

A = hyper_md.wide_mid_fresh7 (the default's first net), B = hyper_md_no_hypernet.wide_large (the large N_D),
C = hyper_md.wide_mid_copies3 (another continuation of the mid N_D). Per case and combination: the mean angle of the
(normalized mean) predicted normals to the clean ones, then the E_a after the 10 vertex updates of a network pass.

Run (two lanes, one thread each; ensemble.log holds the 14 cases measured before the run was stopped):
  OMP_NUM_THREADS=1 python runs/ceiling/ensemble.py cad dragon mechanical2
  OMP_NUM_THREADS=1 python runs/ceiling/ensemble.py cad_flange_000012_s0 organic_blob_000007_s0 nefertiti
"""
import itertools
import sys

import numpy as np
from hypermd import zoo
from hypermd.publish import validation_meshes
from hypermd.tune import noisy_cases, TUNING_NOISE
from hypermd.geometry import face_normals
from hypermd.metrics import angular_error
from hypermd.data.facets import FacetContext
from hypermd.inference import NetworkNormals
import torch
NAMES = ["hyper_md.wide_mid_fresh7", "hyper_md_no_hypernet.wide_large", "hyper_md.wide_mid_copies3"]
entry = zoo.entries()["hyper_md.wide_mid_fresh7_cascade"]
runners = [zoo.resolve(n) for n in NAMES]
meshes = [m for m in validation_meshes(entry.config) if m[0] in sys.argv[1:]]
dev = torch.device("cpu")
for case in noisy_cases(meshes, TUNING_NOISE):
    f, clean, noisy = case["faces"], case["clean"], case["noisy"]
    nc = face_normals(clean, f)
    ctx = FacetContext(f, len(noisy), runners[0].patch)
    preds = []
    for r in runners:
        assert r.patch == runners[0].patch
        preds.append(NetworkNormals(r.net, ctx, dev)(noisy))
    row = [case["mesh"][:10], case["kind"][0] + str(case["level"])]
    for k in (1, 2, 3):
        for combo in itertools.combinations(range(3), k):
            m = sum(preds[i] for i in combo); m /= np.linalg.norm(m, axis=1, keepdims=True)
            e_n = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", m, nc), -1, 1))).mean()
            v = ctx.updater(noisy, m, 10)
            row.append("%s:%.3f/%.3f" % ("".join("ABC"[i] for i in combo), e_n, angular_error(v, f, clean)))
    print(*row, flush=True)
