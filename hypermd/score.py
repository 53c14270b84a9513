"""``python -m hypermd.score``: E_a and E_v of a mesh against its ground truth.

Usage::

    python -m hypermd.score MESH GROUND_TRUTH [--json]

Both meshes must share vertex and face order (a noisy or denoised mesh and
its clean original). Prints E_a (degrees), E_v (x1e-3 bbox diagonals) and the
companion metrics of :mod:`hypermd.metrics`; ``--json`` prints one JSON
object with keys ``E_a``, ``E_v`` (raw, in bbox diagonals), ``median_angle``,
``flipped`` and ``E_surface``.
"""

from __future__ import annotations

import json

from ._cli import Parser, fail, guarded, read_mesh
from .geometry import MeshError, fit_normalization
from .metrics import check_pair, mesh_errors


@guarded
def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m hypermd.score", description="Score a mesh against its ground truth (same vertex and face order).")
    parser.add_argument("mesh", help="denoised or noisy mesh")
    parser.add_argument("ground_truth", help="clean mesh with the same vertices and faces")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    vertices, faces = read_mesh(args.mesh)
    gt_vertices, gt_faces = read_mesh(args.ground_truth)
    try:
        check_pair(vertices, faces, gt_vertices, gt_faces, source=args.mesh)
    except MeshError as exc:
        fail(f"{exc} ({args.ground_truth})")
    # E_v and E_surface are in ground-truth bounding-box diagonals: a reference without extent has none
    fit_normalization(gt_vertices, source=args.ground_truth)
    errors = mesh_errors(vertices, faces, gt_vertices)
    if args.json:
        print(json.dumps(errors.as_dict()))
    else:
        print(f"E_a          {errors.E_a:.4f} deg")
        print(f"E_v          {errors.E_v * 1e3:.4f} x1e-3")
        print(f"median angle {errors.median_angle:.4f} deg")
        print(f"flipped      {errors.flipped:.4%}")
        print(f"E_surface    {errors.E_surface * 1e3:.4f} x1e-3")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
