"""Pictures of an evaluation: before/after renders, per-facet error heatmaps, the summary bar chart.

Matplotlib draws every triangle (about a second per 10k faces), so a mesh
with more than ``cap`` faces is shown as a crop: the ``cap`` facets nearest
to the surface point closest to the camera, at full resolution. A crop shows
the real facets (noise and all), where decimating or subsampling would blur
or perforate them; every panel of a case shows the same facets.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..geometry import face_centroids
from ..render import render_row
from .methods import Method
from .layout import level_mean

ELEV, AZIM = 20.0, -60.0  # render_row's camera
PANELS_PER_ROW = 5


def crop(vertices: np.ndarray, faces: np.ndarray, cap: int | None) -> np.ndarray:
    """Indices of the facets to draw, (K,) int sorted: all of them, or the ``cap`` nearest to the point nearest the camera."""
    if cap is None or len(faces) <= cap:
        return np.arange(len(faces))
    e, a = np.radians(ELEV), np.radians(AZIM)
    towards_camera = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    centroids = face_centroids(vertices, faces)
    centre = centroids[np.argmax(centroids @ towards_camera)]
    return np.sort(np.argpartition(np.linalg.norm(centroids - centre, axis=1), cap - 1)[:cap])


def submesh(vertices: np.ndarray, faces: np.ndarray, keep: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The facets ``keep`` of a mesh with only the vertices they use: ((V', 3), (K, 3))."""
    used, inverse = np.unique(faces[keep], return_inverse=True)
    return vertices[used], inverse.reshape(-1, 3)


def _stack(rows: Sequence[Path], path: Path) -> None:
    """Stack PNG rows vertically into ``path``, padding narrower rows with white."""
    import matplotlib.pyplot as plt

    images = [plt.imread(p) for p in rows]
    width = max(image.shape[1] for image in images)
    plt.imsave(path, np.vstack([np.pad(i, ((0, 0), (0, width - i.shape[1]), (0, 0)), constant_values=1.0) for i in images]))


def wrap_title(title: str, width: int = 20) -> str:
    """Panel title lines of at most ``width`` characters where names allow: a longer line breaks before its last dot
    (``hyper_md.shared_cpu`` -> two lines), and a part still longer before its last underscore within ``width``
    (``gcn_denoiser_head_retrained`` -> ``gcn_denoiser_head`` / ``_retrained``), so neighbouring titles do not overlap
    (20 characters: what a panel of :func:`render_panels` holds at its title font; a 22-character tag such as
    ``hyper_md.wide_mid_p125`` ran into the next panel's)."""
    lines = []
    for line in title.split("\n"):
        cut = line.rfind(".")
        for part in [line[:cut], line[cut:]] if len(line) > width and cut > 0 else [line]:
            while len(part) > width and (cut := part.rfind("_", 1, width)) > 0:
                lines.append(part[:cut])
                part = part[cut:]
            lines.append(part)
    return "\n".join(lines)


def render_panels(
    path: Path,
    faces: np.ndarray,
    panels: Sequence[tuple[str, np.ndarray]],
    keep: np.ndarray,
    values: Sequence[np.ndarray] | None = None,
    error_max: float | None = None,
) -> Path:
    """Render ``(title, vertices (V, 3))`` panels sharing ``faces``, restricted to the facets ``keep``; ``values`` (F,) colour them.

    Panels run in rows of :data:`PANELS_PER_ROW`, so a dozen methods stay legible.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    meshes = [submesh(v, faces, keep) for _, v in panels]
    titles = [wrap_title(title) for title, _ in panels]
    if len(keep) < len(faces):
        titles[0] += f"\n(crop: {len(keep):,} of {len(faces):,} faces)"
    colours = None if values is None else [x[keep] for x in values]
    rows = []
    for k, start in enumerate(range(0, len(panels), PANELS_PER_ROW)):
        part = slice(start, start + PANELS_PER_ROW)
        row = path if len(panels) <= PANELS_PER_ROW else path.with_name(f".{path.stem}.row{k}.png")
        if colours is None:
            render_row(meshes[part], row, titles=titles[part], size=3.0)
        else:
            render_row(meshes[part], row, titles=titles[part], values=colours[part], cmap="inferno", vmin=0.0, vmax=error_max, size=3.0,
                       colorbar="angle error (degrees)")
        rows.append(row)
    if len(rows) > 1:
        _stack(rows, path)
        for row in rows:
            row.unlink()
    return path


def summary_plot(path: Path, records: Sequence[Mapping], methods: Sequence[Method], testsets: Mapping[str, Sequence[float | None]]) -> Path:
    """Bar chart of mean E_a per method: one panel per test set, one bar per noise level (or one for published pairs)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    present = [t for t in testsets if any(r["testset"] == t for r in records)]
    fig, axes = plt.subplots(1, max(len(present), 1), figsize=(1.0 + 0.8 * len(methods) * max(len(present), 1), 4.0), squeeze=False)
    for ax, testset in zip(axes[0], present):
        levels = list(testsets[testset])
        width = 0.8 / len(levels)
        x = np.arange(len(methods))
        for j, level in enumerate(levels):
            heights = []
            for m in methods:
                mean = level_mean([r for r in records if r["testset"] == testset and r["method"] == m.key and r["level"] == level], "E_a")
                heights.append(np.nan if mean is None else mean)
            ax.bar(x + (j - (len(levels) - 1) / 2) * width, heights, width, label="published noise" if level is None else f"noise {level:g}")
        ax.set_xticks(x, [m.label for m in methods], rotation=45, ha="right")
        ax.set_ylabel("mean E_a (degrees)")
        ax.set_title(testset)
        ax.legend(fontsize="small")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
