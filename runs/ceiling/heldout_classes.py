"""Per clean-surface class (benchmarks/error_classes.py's classes), on cached held-out training cases of the default
(benchmarks/refine_trend.py cache DIR ...): the error of the network's last predicted normals, of the mesh after the
network passes, after the default's refinement, and of BNF at its oracle setting for the case
(runs/heldout_filters/hyper_md.wide_mid_copies3_cascade.json; the same seeded noisy copies).

Run: OMP_NUM_THREADS=2 python runs/ceiling/heldout_classes.py DIR CASE [CASE ...] > runs/ceiling/heldout_classes.log
(CASE: a cache file's stem, e.g. nefertiti__gaussian_0.1)
"""
import importlib.util
import json
import sys
from pathlib import Path

import numpy as np

from hypermd import zoo
from hypermd.baselines import create_baseline
from hypermd.baselines.guided_normal import GuidedFiltering
from hypermd.geometry import face_normals, normal_angles
from hypermd.inference import guided_refinement
from hypermd.publish import validation_meshes
from hypermd.tune import noisy_cases

spec = importlib.util.spec_from_file_location("error_classes", Path(__file__).resolve().parents[2] / "benchmarks" / "error_classes.py")
error_classes = importlib.util.module_from_spec(spec)
spec.loader.exec_module(error_classes)

schedule = zoo.resolve("hyper_md.wide_mid_fresh7_cascade").schedule_of()
record = json.load(open("runs/heldout_filters/hyper_md.wide_mid_copies3_cascade.json"))["cases"]
oracle = {(c["mesh"], c["kind"], c["level"]): c["filters"]["bnf"]["params"] for c in record}
print("class".ljust(28) + "".join(name.rjust(13) for name in error_classes.NAMES) + "E_a".rjust(9))
for stem in sys.argv[2:]:
    z = np.load(Path(sys.argv[1]) / f"{stem}.npz")
    faces, clean, vertices, guidance = z["faces"], z["clean"], z["vertices"], z["guidance"]
    truth = face_normals(clean, faces)
    labels = error_classes.classes_of(clean, faces)
    mesh, rest = stem.split("__")
    kind, level = rest.rsplit("_", 1)
    refined, taken, _ = guided_refinement(vertices, faces, guidance, schedule, GuidedFiltering(faces, len(vertices)), z["input_normals"])
    # BNF starts from the noisy copy, which the cache does not keep: rebuilt by the one seed rule
    held = [m for m in validation_meshes(zoo.entries()["hyper_md.wide_mid_fresh7_cascade"].config) if m[0] == mesh]
    noisy = next(c["noisy"] for c in noisy_cases(held, [(kind, float(level))]))
    bnf = zoo.resolve(create_baseline("bnf", **oracle[(mesh, kind, float(level))])).run(noisy, faces)[0]
    print(f"{stem} (shares " + " ".join(f"{np.mean(labels == k):.2f}" for k in range(4)) + ")")
    for label, normals in (
        ("  predicted normals", guidance),
        ("  after network passes", face_normals(vertices, faces)),
        (f"  after refinement ({taken} steps)", face_normals(refined, faces)),
        ("  BNF, oracle setting", face_normals(bnf, faces)),
    ):
        angles = normal_angles(normals, truth)
        means = [angles[labels == k].mean() if (labels == k).any() else float("nan") for k in range(4)]
        print(label.ljust(28) + "".join(f"{m:13.2f}" for m in means) + f"{angles.mean():9.3f}", flush=True)
