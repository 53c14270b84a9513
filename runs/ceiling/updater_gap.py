"""How far eq. 5 alone gets: E_a of the noisy held-out training cases after k vertex updates toward the *clean*
normals (k = 10, 30, 100, 300), and with ``run`` the default's own output beside it.

Run: OMP_NUM_THREADS=2 python runs/ceiling/updater_gap.py gt MESH [MESH ...] > runs/ceiling/updater_gap.log
"""
import sys

from hypermd import zoo
from hypermd.publish import validation_meshes
from hypermd.tune import noisy_cases, TUNING_NOISE
from hypermd.geometry import face_normals
from hypermd.geometry.update import VertexUpdater
from hypermd.metrics import angular_error
MODEL = "hyper_md.wide_mid_fresh7_cascade"
entry = zoo.entries()[MODEL]
runner = zoo.resolve(MODEL)
meshes = [m for m in validation_meshes(entry.config) if m[0] in sys.argv[2:]]
run = sys.argv[1] == "run"
for case in noisy_cases(meshes, TUNING_NOISE):
    f, clean, noisy = case["faces"], case["clean"], case["noisy"]
    nc = face_normals(clean, f)
    up = VertexUpdater(f, len(clean))
    row = [case["mesh"], case["kind"], case["level"], len(f), "noisy %.3f" % angular_error(noisy, f, clean)]
    v = noisy
    done = 0
    for k in (10, 30, 100, 300):
        v = up(v, nc, k - done); done = k
        row.append("gt%d %.3f" % (k, angular_error(v, f, clean)))
    if run:
        out, rep = runner.run(noisy, f)
        row.append("final %.3f" % angular_error(out, f, clean))
    print(*row, flush=True)
