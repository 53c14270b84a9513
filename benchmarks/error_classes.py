"""Where the error is: mean facet normal error per class of the clean surface, for every method's output of a pair.

Run: ``python benchmarks/error_classes.py [--outputs runs/evaluate/wide/meshes/published] [--clean
../shared/meshes/test/clean] [--methods NAME ...]``.

Measurement only (nothing is chosen by it): for each mesh folder under ``--outputs`` (the denoised meshes an
evaluate run saved, ``METHOD.ply``, face for face with the clean mesh of the same name) the facets are put in
classes by the clean surface's :func:`~hypermd.inference.network.ring_spread` (the largest angle between a facet's
clean normal and that of a facet sharing a vertex with it): flat (under 5 degrees), curved (5-20), strongly curved
or small detail (20-60) and creases (60 and more). Prints each class's share of the facets and each method's mean
angle (degrees) in every class and overall (the overall mean is E_a). ``--shares DIR ...`` prints instead how the
facets of the clean meshes in those folders fall into the classes (``--shares ../shared/meshes/train``).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

import numpy as np

from hypermd.data.facets import FacetContext, PatchSettings
from hypermd.geometry import face_normals, load_mesh, normal_angles
from hypermd.inference.network import ring_spread

#: Class bounds in degrees of the clean 1-ring spread: [low, high).
CLASSES = ((0.0, 5.0), (5.0, 20.0), (20.0, 60.0), (60.0, 181.0))
NAMES = ("flat <5", "curved 5-20", "20-60", "crease >=60")


def classes_of(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) int: the class index of every facet of a clean mesh (:data:`CLASSES`)."""
    rings = FacetContext(faces, len(vertices), PatchSettings()).vertex_rings
    spread = ring_spread(face_normals(vertices, faces), rings)
    return np.searchsorted([high for _, high in CLASSES[:-1]], spread, side="right")


def class_means(vertices: np.ndarray, clean_normals: np.ndarray, faces: np.ndarray, labels: np.ndarray) -> list[float]:
    """Mean normal angle (degrees) of each class (NaN for an empty one), then over all facets."""
    angles = normal_angles(face_normals(vertices, faces), clean_normals)
    means = [float(angles[labels == k].mean()) if (labels == k).any() else float("nan") for k in range(len(CLASSES))]
    return means + [float(angles.mean())]


def print_shares(folders: list[Path]) -> int:
    """The share of each class among the facets of every mesh in ``folders``, and over all of them together."""
    total, count = np.zeros(len(CLASSES)), 0
    print("mesh".ljust(40) + "faces".rjust(9) + "".join(name.rjust(13) for name in NAMES))
    for path in sorted(p for folder in folders for p in folder.iterdir() if p.suffix.lower() in (".obj", ".off", ".ply", ".stl")):
        vertices, faces = load_mesh(path)
        histogram = np.bincount(classes_of(vertices, faces), minlength=len(CLASSES))
        total, count = total + histogram, count + len(faces)
        print(f"{path.parent.name}/{path.name}".ljust(40) + f"{len(faces):9d}" + "".join(f"{x:13.2f}" for x in histogram / len(faces)))
    if not count:
        print(f"no meshes in {[str(f) for f in folders]}", file=sys.stderr)
        return 2
    print("all facets".ljust(40) + f"{count:9d}" + "".join(f"{x:13.3f}" for x in total / count))
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--outputs", type=Path, default=Path("runs/evaluate/wide/meshes/published"))
    parser.add_argument("--clean", type=Path, default=None, help="clean meshes (default: $HYPERMD_MESHES/test/clean, HYPERMD_MESHES defaulting to ../shared/meshes)")
    parser.add_argument("--methods", nargs="*", help="method files to show (default: every one in the folder)")
    parser.add_argument(
        "--shares", nargs="+", type=Path, metavar="MESH_DIR",
        help="instead: print the class shares of every clean mesh in these folders (e.g. the training meshes), and overall",
    )
    args = parser.parse_args(argv)
    if args.shares:
        return print_shares(args.shares)
    meshes = Path(os.environ.get("HYPERMD_MESHES", Path(__file__).resolve().parents[1] / ".." / "shared" / "meshes"))
    clean_dir = args.clean or meshes / "test" / "clean"
    folders = sorted(p for p in args.outputs.iterdir() if p.is_dir()) if args.outputs.is_dir() else []
    if not folders:
        print(f"{args.outputs}: no mesh folders (run python -m hypermd.evaluate with its meshes saved)", file=sys.stderr)
        return 2
    for folder in folders:
        found = sorted(clean_dir.glob(folder.name + ".*"))
        if not found:
            print(f"{folder.name}: no clean mesh in {clean_dir}; skipped", file=sys.stderr)
            continue
        vertices, faces = load_mesh(found[0])
        labels, truth = classes_of(vertices, faces), face_normals(vertices, faces)
        shares = " ".join(f"{name} {np.mean(labels == k):.2f}" for k, name in enumerate(NAMES))
        print(f"\n{folder.name} ({len(faces)} faces; shares: {shares})")
        print("method".ljust(40) + "".join(name.rjust(13) for name in NAMES) + "E_a".rjust(9))
        for path in sorted(folder.glob("*.ply")):
            if args.methods and path.stem not in args.methods:
                continue
            out, out_faces = load_mesh(path)
            if not np.array_equal(out_faces, faces):
                print(f"{path}: faces differ from {found[0]}; skipped", file=sys.stderr)
                continue
            *means, total = class_means(out, truth, faces, labels)
            print(path.stem.ljust(40) + "".join(f"{m:13.2f}" for m in means) + f"{total:9.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
