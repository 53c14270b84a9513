"""A directory of clean meshes, optionally paired with noisy ones (the CNR layout)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from ...geometry import SUPPORTED_SUFFIXES, MeshError, load_mesh
from ...atomic import sha256_of
from . import MeshSample, resolve_path

#: ``NAME_n3`` (CNR synthetic) or ``NAME_noisy`` (CNR Kinect) pairs with ``NAME``.
NOISY_NAME = re.compile(r"^(?P<name>.+?)_(?:n\d+|noisy)$")


def _mesh_files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in SUPPORTED_SUFFIXES)


class FolderSource:
    """Clean meshes of a directory (obj/off/ply/stl, not recursive), sorted by file name.

    Parameters
    ----------
    path
        Directory of clean meshes; relative paths start from the original
        working directory (:func:`resolve_path`).
    noisy_path
        Optional directory of noisy meshes paired by name (``NAME_n1.obj``,
        ``NAME_noisy.obj``); a clean mesh with partners is trained on them
        instead of on synthetic noise.
    """

    def __init__(self, path: str | os.PathLike, noisy_path: str | os.PathLike | None = None) -> None:
        self.path = resolve_path(path)
        self.noisy_path = None if noisy_path is None else resolve_path(noisy_path)

    def __repr__(self) -> str:
        noisy = None if self.noisy_path is None else str(self.noisy_path)
        return f"FolderSource(path={str(self.path)!r}, noisy_path={noisy!r})"

    def files(self) -> list[Path]:
        """The clean mesh files; raises ``FileNotFoundError`` when there are none."""
        if not self.path.is_dir():
            raise FileNotFoundError(f"mesh folder {self.path} does not exist")
        files = _mesh_files(self.path)
        if not files:
            raise FileNotFoundError(
                f"mesh folder {self.path} holds no meshes (expected {', '.join(SUPPORTED_SUFFIXES)} files)"
            )
        return files

    def partners(self) -> dict[str, list[Path]]:
        """Noisy files per clean mesh stem, sorted."""
        if self.noisy_path is None:
            return {}
        if not self.noisy_path.is_dir():
            raise FileNotFoundError(f"noisy mesh folder {self.noisy_path} does not exist")
        out: dict[str, list[Path]] = {}
        for p in _mesh_files(self.noisy_path):
            m = NOISY_NAME.match(p.stem)
            out.setdefault(m.group("name") if m else p.stem, []).append(p)
        return out

    def fingerprint(self) -> dict:
        partners = self.partners()
        return {
            "kind": "folder",
            "meshes": [
                [p.name, sha256_of(p), [[q.name, sha256_of(q)] for q in partners.get(p.stem, [])]]
                for p in self.files()
            ],
        }

    def __len__(self) -> int:
        return len(self.files())

    def describe(self, index: int) -> str:
        return str(self.files()[index])

    def load(self, index: int) -> MeshSample:
        path = self.files()[index]
        vertices, faces = load_mesh(path)
        noisy = []
        for q in self.partners().get(path.stem, []):
            nv, nf = load_mesh(q)
            if nf.shape != faces.shape or not np.array_equal(nf, faces) or nv.shape != vertices.shape:
                raise MeshError(q, f"does not have the vertices and faces of its clean mesh {path.name}")
            noisy.append((q.stem, nv))
        if self.noisy_path is not None and not noisy:
            raise MeshError(path, f"has no noisy partner in {self.noisy_path}")
        return MeshSample(path.stem, vertices, faces, tuple(noisy))
