"""Denoising error metrics: the paper's E_a and E_v, and three companions.

Plain functions work on one denoised mesh and its ground truth (same faces);
the evaluation (:mod:`hypermd.evaluation`) and the ``score`` CLI both call
:func:`mesh_errors`, and the tables average its per-mesh values as the paper
does (every mesh weighs the same, whatever its face count).
:class:`NormalAngleError` is the torchmetrics ``Metric`` of validation on
patches (mean angle between predicted and target normals, per category too).

* ``E_a`` (eq. 6): mean angle, in degrees, between denoised and ground-truth
  face normals.
* ``E_v`` (eq. 7): mean over denoised vertices of the distance to the nearest
  ground-truth vertex, both meshes divided by the ground truth's bounding-box
  diagonal (tables print it x1e-3 or x1e-4).
* ``median_angle``: median of the same angles (robust to a few flips).
* ``flipped``: share of faces whose normal is more than 90 degrees off. Normal
  filters cannot undo a flip, and a few percent of flips dominate a mean E_a.
* ``E_surface``: mean distance of denoised vertices to the ground-truth
  *surface* (closest point on any triangle), same scaling as E_v;
  nearest-vertex E_v also counts harmless drift along the surface.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch
import trimesh
from scipy.spatial import cKDTree
from torchmetrics import Metric

from .geometry import MeshError, bbox_diagonal, face_normals, normal_angles

METRIC_NAMES = ("E_a", "E_v", "median_angle", "flipped", "E_surface")


def face_angle_errors(vertices: np.ndarray, faces: np.ndarray, gt_vertices: np.ndarray) -> np.ndarray:
    """Per-face normal angle (degrees) between a denoised mesh and its ground truth sharing ``faces``: (F,)."""
    return normal_angles(face_normals(vertices, faces), face_normals(gt_vertices, faces))


def angular_error(vertices: np.ndarray, faces: np.ndarray, gt_vertices: np.ndarray) -> float:
    """E_a (eq. 6) in degrees."""
    return float(face_angle_errors(vertices, faces, gt_vertices).mean())


def angular_error_to(faces: np.ndarray, gt_vertices: np.ndarray) -> Callable[[np.ndarray], float]:
    """:func:`angular_error` against one ground truth, as ``e_a(vertices) -> float``, its face normals computed once.

    For scoring many meshes against the same clean one (an oracle scoring every iteration of a filter): the clean
    normals are about 40 % of a single :func:`angular_error`.
    """
    faces = np.asarray(faces)
    gt_normals = face_normals(gt_vertices, faces)

    def e_a(vertices: np.ndarray) -> float:
        return float(normal_angles(face_normals(vertices, faces), gt_normals).mean())

    return e_a


def _gt_diagonal(gt_vertices: np.ndarray) -> float:
    """The ground truth's bounding-box diagonal, the unit of E_v; a reference without extent is a :class:`MeshError`."""
    diagonal = bbox_diagonal(gt_vertices)
    if not diagonal > 0:
        raise MeshError("<ground truth>", "all vertices coincide: the bounding box has zero diagonal, so E_v has no unit")
    return diagonal


def vertex_error(vertices: np.ndarray, gt_vertices: np.ndarray) -> float:
    """E_v (eq. 7): mean nearest-ground-truth-vertex distance, in ground-truth bbox diagonals."""
    diagonal = _gt_diagonal(gt_vertices)
    distance, _ = cKDTree(np.asarray(gt_vertices, dtype=np.float64)).query(np.asarray(vertices, dtype=np.float64))
    return float(distance.mean() / diagonal)


def surface_error(vertices: np.ndarray, gt_vertices: np.ndarray, gt_faces: np.ndarray) -> float:
    """Mean distance of the vertices to the ground-truth surface, in ground-truth bbox diagonals."""
    diagonal = _gt_diagonal(gt_vertices)
    gt = trimesh.Trimesh(np.asarray(gt_vertices, dtype=np.float64), np.asarray(gt_faces), process=False)
    _, distance, _ = trimesh.proximity.closest_point(gt, np.asarray(vertices, dtype=np.float64))
    return float(np.mean(distance) / diagonal)


@dataclass(frozen=True)
class DenoisingErrors:
    """All metrics of one mesh (angles in degrees, distances in bbox diagonals, flipped as a fraction).

    ``E_surface`` is None when it was not computed.
    """

    E_a: float
    E_v: float
    median_angle: float
    flipped: float
    E_surface: float | None

    def as_dict(self) -> dict[str, float]:
        return asdict(self)


def check_pair(vertices: np.ndarray, faces: np.ndarray, gt_vertices: np.ndarray, gt_faces: np.ndarray, source: object = "<mesh>") -> None:
    """Raise :class:`MeshError` unless the two meshes correspond vertex for vertex and face for face."""
    if len(vertices) != len(gt_vertices):
        raise MeshError(source, f"has {len(vertices)} vertices but the ground truth has {len(gt_vertices)}: the meshes do not correspond")
    if len(faces) != len(gt_faces):
        raise MeshError(source, f"has {len(faces)} faces but the ground truth has {len(gt_faces)}: the meshes do not correspond")
    if not np.array_equal(np.asarray(faces), np.asarray(gt_faces)):
        raise MeshError(source, "face lists differ from the ground truth's: the meshes do not correspond face for face")


def mesh_errors(
    vertices: np.ndarray, faces: np.ndarray, gt_vertices: np.ndarray, gt_faces: np.ndarray | None = None, surface: bool = True
) -> DenoisingErrors:
    """Every metric of a denoised mesh against its ground truth.

    Parameters
    ----------
    vertices : (V, 3) float
        Denoised vertices.
    faces : (F, 3) int
        Shared faces.
    gt_vertices : (V, 3) float
    gt_faces : (F, 3) int, optional
        Checked to equal ``faces`` when given.
    surface
        Compute ``E_surface`` (an exact closest-point query, the slowest metric).
        When False the field is None.
    """
    if gt_faces is not None:
        check_pair(vertices, faces, gt_vertices, gt_faces)
    angles = face_angle_errors(vertices, faces, gt_vertices)
    return DenoisingErrors(
        E_a=float(angles.mean()),
        E_v=vertex_error(vertices, gt_vertices),
        median_angle=float(np.median(angles)),
        flipped=float(np.mean(angles > 90.0)),
        E_surface=surface_error(vertices, gt_vertices, faces) if surface else None,
    )


def normal_angle_degrees(pred: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Angle in degrees between the directions of ``pred`` and ``target``, (B, 3), (B, 3) -> (B,) float64.

    Both are normalized first; atan2 of the cross and dot products stays accurate near 0 and 180 degrees.
    """
    p = torch.nn.functional.normalize(pred.to(torch.float64), dim=-1)
    t = torch.nn.functional.normalize(target.to(torch.float64), dim=-1)
    return torch.rad2deg(torch.atan2(torch.linalg.cross(p, t).norm(dim=-1), (p * t).sum(-1)))


class NormalAngleError(Metric):
    """Mean angle in degrees between predicted and target unit normals, (B, 3) batches; also per category.

    Used for validation of the networks on patches: ``update(pred, target, category)``
    with categories 1..12; ``compute()`` gives ``{"angle": mean, "angle/cat01": ..., ...}``
    (categories without samples are left out).
    """

    full_state_update = False

    def __init__(self, n_categories: int = 12, **kwargs) -> None:
        super().__init__(**kwargs)
        self.n_categories = n_categories
        self.add_state("total", default=torch.zeros(n_categories + 1, dtype=torch.float64), dist_reduce_fx="sum")
        self.add_state("count", default=torch.zeros(n_categories + 1, dtype=torch.float64), dist_reduce_fx="sum")

    def update(self, pred: torch.Tensor, target: torch.Tensor, category: torch.Tensor | None = None) -> None:  # type: ignore[override]
        angle = normal_angle_degrees(pred.detach(), target.detach())
        cat = torch.zeros_like(angle, dtype=torch.long) if category is None else category.detach().long().clamp(0, self.n_categories)
        self.total += torch.bincount(cat, weights=angle, minlength=self.n_categories + 1)
        self.count += torch.bincount(cat, minlength=self.n_categories + 1).to(torch.float64)

    def compute(self) -> dict[str, torch.Tensor]:
        out = {"angle": self.total.sum() / self.count.sum().clamp(min=1)}
        for c in range(1, self.n_categories + 1):
            if self.count[c] > 0:
                out[f"angle/cat{c:02d}"] = self.total[c] / self.count[c]
        return out
