"""The everyday smoothers, called from their libraries: trimesh's Laplacian and Taubin, MeshLab's filters.

trimesh (``trimesh.smoothing``) works in place on a ``Trimesh`` built with
``process=False`` so that vertex order is kept. Its umbrella operator divides by
the vertex degree, so an isolated vertex (degree 0) would turn into NaN.

MeshLab's filters run through pymeshlab (the optional ``[baselines]`` extra);
they are registered only when it is installed. pymeshlab keeps vertex order,
but its two-step filter refuses meshes with unreferenced vertices. So every
smoother here runs on the vertices that faces use, and the others stay in place.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable

import numpy as np
import trimesh

from .registry import register_baseline


def _referenced(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The vertices that faces use (ascending) and the faces renumbered over them, as int32."""
    used, local = np.unique(faces, return_inverse=True)
    return used, local.reshape(-1, 3).astype(np.int32)


def _with_trimesh(vertices: np.ndarray, faces: np.ndarray, smooth: Callable[[trimesh.Trimesh], object]) -> np.ndarray:
    """Apply an in-place trimesh filter to the referenced vertices; the others stay in place."""
    used, local = _referenced(vertices, faces)
    mesh = trimesh.Trimesh(vertices=vertices[used], faces=local, process=False)
    smooth(mesh)
    out = vertices.copy()
    out[used] = mesh.vertices
    return out


@register_baseline(
    "laplacian", grid={"lamb": (0.3, 0.5, 0.7), "iterations": (1, 3, 10, 30)}, bounds={"lamb": (0.05, 1.0), "iterations": (1, 300)}
)
def laplacian_smoothing(
    vertices: np.ndarray, faces: np.ndarray, *, lamb: float = 0.5, iterations: int = 10, volume_constraint: bool = True
) -> np.ndarray:
    """``trimesh.smoothing.filter_laplacian`` (explicit umbrella steps), trimesh's defaults.

    Parameters
    ----------
    lamb
        Step size of each umbrella step (0.5).
    iterations
        Steps (10).
    volume_constraint
        Rescale about the centre of mass to the initial volume after each step
        (trimesh's default). Applied only to watertight meshes: an open mesh
        has no volume to keep.
    """

    def smooth(mesh: trimesh.Trimesh) -> None:
        keep_volume = volume_constraint and mesh.is_watertight and abs(mesh.volume) > 0
        trimesh.smoothing.filter_laplacian(mesh, lamb=lamb, iterations=iterations, volume_constraint=keep_volume)

    return _with_trimesh(vertices, faces, smooth)


@register_baseline(
    "taubin", grid={"lamb": (0.3, 0.5, 0.7), "iterations": (1, 3, 10, 30)}, bounds={"lamb": (0.05, 1.0), "iterations": (1, 300)}
)
def taubin_smoothing(
    vertices: np.ndarray, faces: np.ndarray, *, lamb: float = 0.5, nu: float = 0.5, iterations: int = 10
) -> np.ndarray:
    """``trimesh.smoothing.filter_taubin`` (Taubin 1995, lambda|mu), trimesh's defaults.

    Parameters
    ----------
    lamb
        Shrinking step (0.5).
    nu
        Inflating step (0.5; trimesh's mu = -nu).
    iterations
        Steps, alternating shrink and inflate (10).
    """
    return _with_trimesh(
        vertices, faces, lambda mesh: trimesh.smoothing.filter_taubin(mesh, lamb=lamb, nu=nu, iterations=iterations)
    )


def _meshlab(vertices: np.ndarray, faces: np.ndarray, filter_name: str, repeats: int = 1, **params: object) -> np.ndarray:
    """Run a pymeshlab coordinate filter ``repeats`` times on the referenced vertices."""
    import pymeshlab

    used, local = _referenced(vertices, faces)
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=vertices[used], face_matrix=local))
    for _ in range(repeats):
        getattr(ms, filter_name)(**params)
    out = vertices.copy()
    out[used] = ms.current_mesh().vertex_matrix()
    return out


#: Oracle-tuning grid of both two-step entries: around the tuned setting, where
#: fewer normal steps per outer step and more outer steps did best.
TWO_STEP_GRID = {"stepsmoothnum": (6, 10, 20), "normalthr": (60.0, 75.0), "stepnormalnum": (1, 2)}

if importlib.util.find_spec("pymeshlab") is not None:

    @register_baseline("meshlab_twostep", grid=TWO_STEP_GRID)
    def meshlab_two_step(
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        stepsmoothnum: int = 3,
        normalthr: float = 60.0,
        stepnormalnum: int = 20,
        stepfitnum: int = 20,
    ) -> np.ndarray:
        """MeshLab's two-step smoothing (normal smoothing, then vertex fitting), MeshLab's defaults.

        Parameters
        ----------
        stepsmoothnum
            Outer smoothing steps (3).
        normalthr
            Feature angle in degrees: normals further apart are not averaged (60).
        stepnormalnum, stepfitnum
            Normal smoothing and vertex fitting steps per outer step (20, 20).
        """
        return _meshlab(
            vertices, faces, "apply_coord_two_steps_smoothing",
            stepsmoothnum=stepsmoothnum, normalthr=normalthr, stepnormalnum=stepnormalnum, stepfitnum=stepfitnum,
        )

    @register_baseline("meshlab_twostep_tuned", grid=TWO_STEP_GRID)
    def meshlab_two_step_tuned(
        vertices: np.ndarray,
        faces: np.ndarray,
        *,
        stepsmoothnum: int = 10,
        normalthr: float = 60.0,
        stepnormalnum: int = 2,
        stepfitnum: int = 10,
    ) -> np.ndarray:
        """MeshLab's two-step smoothing with a setting that works where its defaults barely smooth.

        Chosen from a sweep of 162 settings on the published noisy ``block``
        (Gaussian 0.4) and a noisy subdivided box (Gaussian 0.3): 10 outer
        steps of 2 normal steps and 10 fitting steps gave mean normal errors
        of 7.9 and 5.2 degrees there, against 17.6 and 14.5 for the defaults.
        """
        return meshlab_two_step(
            vertices, faces, stepsmoothnum=stepsmoothnum, normalthr=normalthr, stepnormalnum=stepnormalnum, stepfitnum=stepfitnum
        )

    @register_baseline("meshlab_taubin", grid={"lambda_": (0.3, 0.5, 0.7), "stepsmoothnum": (3, 10, 30)})
    def meshlab_taubin(
        vertices: np.ndarray, faces: np.ndarray, *, lambda_: float = 0.5, mu: float = -0.53, stepsmoothnum: int = 10
    ) -> np.ndarray:
        """MeshLab's Taubin smoothing, MeshLab's defaults (lambda 0.5, mu -0.53, 10 steps)."""
        return _meshlab(vertices, faces, "apply_coord_taubin_smoothing", lambda_=lambda_, mu=mu, stepsmoothnum=stepsmoothnum)

    @register_baseline("meshlab_hc", grid={"iterations": (1, 2, 3, 5, 10)})
    def meshlab_hc(vertices: np.ndarray, faces: np.ndarray, *, iterations: int = 1) -> np.ndarray:
        """MeshLab's HC-Laplacian smoothing (Vollmer et al. 1999); the filter has no parameters, ``iterations`` repeats it."""
        return _meshlab(vertices, faces, "apply_coord_hc_laplacian_smoothing", repeats=iterations)
