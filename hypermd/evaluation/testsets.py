"""Test sets of ``evaluate``: clean meshes with seeded synthetic noise, published noisy/clean pairs, scans.

A test set is a mapping with ``clean`` (a folder of clean meshes) and,
optionally, ``noisy`` (a folder of published noisy partners):

* without ``noisy`` (the paper's protocol): every clean mesh is scale-normalized
  (bounding-box diagonal 1) and given Gaussian noise at every level, in mean
  edge lengths, seeded by :func:`~hypermd.data.sources.noise_seed` (the seed, the mesh name and the
  level, so a mesh gets the same noise whatever else is in the folder);
* with ``noisy``: each noisy file is scored against the clean file of the same
  stem (or ``NAME`` for the CNR names ``NAME_n1``, ``NAME_noisy``), both as
  stored (E_a and E_v do not depend on scale);
* scans (:func:`scan_entries`): inputs without ground truth.

Simple vs complex (Table 2's split) is decided per clean mesh, first rule that answers:

1. the config's ``kinds`` mapping (mesh name -> ``simple`` | ``complex``);
2. a ``MANIFEST.tsv`` with ``path`` and ``kind`` columns in the clean folder or
   up to two folders above it (``../shared/meshes/MANIFEST.tsv`` lists
   ``test/clean/NAME.obj``), rows matched by resolved path;
3. :func:`sharp_crease_kind` of the clean mesh.
"""

from __future__ import annotations

import csv
import fnmatch
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..data.sources import NOISY_NAME, noise_seed, noisy_copy, resolve_path
from ..geometry import SUPPORTED_SUFFIXES, MeshError, edge_faces, face_edge_adjacency, face_normals, load_mesh, normal_angles, normalize_scale
from ..metrics import check_pair

KINDS = ("simple", "complex")
#: A dihedral angle above this is a crease; a CAD crease is nearly always far above it.
CREASE_DEGREES = 60.0
#: A bend above this is a feature at all (crease or organic fold).
BEND_DEGREES = 30.0


@dataclass(frozen=True)
class MeshEntry:
    """One mesh of a test set, not loaded yet: ``levels`` are its noise levels (``(None,)`` for a given noisy input).

    ``noise`` is the kind of synthetic noise: ``gaussian`` (sigma = level mean
    edge lengths, along the normal) or ``impulsive`` (a ``level`` share of the
    vertices displaced by level mean edge lengths, GCN-Denoiser's generator).
    """

    testset: str
    name: str
    clean: Path | None
    noisy: Path | None
    levels: tuple[float | None, ...]
    noise: str = "gaussian"


@dataclass(frozen=True)
class Case:
    """One noisy input and its ground truth.

    Attributes
    ----------
    testset, mesh
        Names; ``level`` is the synthetic noise level or None for a given noisy input.
    kind
        ``simple`` or ``complex``; None for a scan.
    vertices : (V, 3) float64
        The noisy input.
    faces : (F, 3) int64
    clean : (V, 3) float64 or None
        Ground truth with the same faces (None for a scan).
    identity
        What made the input (files, level, seed, direction): results are reused only for the same identity.
    """

    testset: str
    mesh: str
    level: float | None
    kind: str | None
    vertices: np.ndarray
    faces: np.ndarray
    clean: np.ndarray | None
    identity: dict

    @property
    def name(self) -> str:
        """File-name id of the case: ``MESH_LEVEL`` or ``MESH``."""
        return self.mesh if self.level is None else f"{self.mesh}_{self.level:g}"


def _mesh_files(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise FileNotFoundError(f"test folder {folder} does not exist")
    return sorted(p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in SUPPORTED_SUFFIXES)


def _selected(name: str, patterns: Sequence[str] | None) -> bool:
    return patterns is None or any(fnmatch.fnmatchcase(name, p) for p in patterns)


def testset_levels(spec: Mapping, levels: Sequence[float]) -> list[float | None]:
    """The noise levels of a test set: ``[None]`` for published pairs, else its own ``levels`` or the config's."""
    if spec.get("noisy") is not None:
        return [None]
    return [float(x) for x in (spec.get("levels") or levels)]


def testset_entries(name: str, spec: Mapping, levels: Sequence[float], meshes: Sequence[str] | None = None) -> list[MeshEntry]:
    """The meshes of one test set, filtered by name patterns.

    ``spec``: ``clean`` and optional ``noisy`` folders; for synthetic noise
    optionally its own ``levels`` (default: ``levels``) and ``noise``
    (``gaussian``, the default, or ``impulsive``).
    """
    if "clean" not in spec:
        raise ValueError(f"test set {name!r} needs a 'clean' folder")
    noise = str(spec.get("noise") or "gaussian")
    if noise not in ("gaussian", "impulsive"):
        raise ValueError(f"test set {name!r}: noise must be 'gaussian' or 'impulsive', got {noise!r}")
    clean = {p.stem: p for p in _mesh_files(resolve_path(spec["clean"]))}
    if spec.get("noisy") is None:
        chosen = tuple(testset_levels(spec, levels))
        return [MeshEntry(name, stem, path, None, chosen, noise) for stem, path in clean.items() if _selected(stem, meshes)]
    out = []
    for path in _mesh_files(resolve_path(spec["noisy"])):
        match = NOISY_NAME.match(path.stem)
        partner = clean.get(path.stem) or (clean.get(match.group("name")) if match else None)
        if partner is not None and _selected(path.stem, meshes):
            out.append(MeshEntry(name, path.stem, partner, path, (None,)))
    if not out:
        raise FileNotFoundError(f"test set {name!r}: no noisy mesh in {spec['noisy']} has a clean partner in {spec['clean']}")
    return out


def scan_entries(folder: str | Path, meshes: Sequence[str] | None = None) -> list[MeshEntry]:
    """Real scans (no ground truth) of a folder, filtered by name patterns."""
    return [MeshEntry("scans", p.stem, None, p, (None,)) for p in _mesh_files(resolve_path(folder)) if _selected(p.stem, meshes)]


@functools.lru_cache(maxsize=None)
def _manifest_kinds(manifest: Path) -> dict[Path, str]:
    with open(manifest, newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    return {(manifest.parent / r["path"]).resolve(): r["kind"] for r in rows if r.get("path") and r.get("kind") in KINDS}


def manifest_kind(path: Path) -> str | None:
    """The ``kind`` a ``MANIFEST.tsv`` in the mesh's folder or up to two folders above gives it, if any."""
    path = path.resolve()
    for folder in list(path.parents)[:3]:
        manifest = folder / "MANIFEST.tsv"
        if manifest.is_file():
            kind = _manifest_kinds(manifest).get(path)
            if kind is not None:
                return kind
    return None


def sharp_crease_kind(vertices: np.ndarray, faces: np.ndarray) -> str:
    """``simple`` for a CAD-like mesh with crisp creases, else ``complex``.

    Simple when at least 0.5 % of the interior edges have a dihedral angle above
    :data:`CREASE_DEGREES` and those make up at least 40 % of the edges bent by
    more than :data:`BEND_DEGREES`: CAD creases are near 90 degrees, while the
    folds of organic shapes spread over moderate angles. On the 20 labelled
    shared meshes this agrees with the manifest except for ``rocker-arm``
    (a CAD part with only rounded edges, which it calls complex).
    """
    normals = face_normals(vertices, faces)
    pairs = face_edge_adjacency(faces).tocoo()
    upper = pairs.row < pairs.col
    angles = normal_angles(normals[pairs.row[upper]], normals[pairs.col[upper]])
    _, _, counts = edge_faces(faces)
    interior = max(int(np.sum(counts == 2)), 1)
    creases, bends = int(np.sum(angles > CREASE_DEGREES)), int(np.sum(angles > BEND_DEGREES))
    return "simple" if creases >= 0.005 * interior and creases >= 0.4 * max(bends, 1) else "complex"


def mesh_kind(name: str, path: Path, vertices: np.ndarray, faces: np.ndarray, kinds: Mapping[str, str] | None = None) -> str:
    """Simple or complex, by the rules of the module docstring."""
    given = (kinds or {}).get(name)
    if given is not None:
        if given not in KINDS:
            raise ValueError(f"kinds: mesh {name!r} has kind {given!r}; expected one of {KINDS}")
        return given
    return manifest_kind(path) or sharp_crease_kind(vertices, faces)


def load_cases(
    entry: MeshEntry,
    seed: int = 0,
    direction: str = "normal",
    kinds: Mapping[str, str] | None = None,
    max_faces: int | None = None,
) -> list[Case]:
    """The cases of one mesh (one per noise level); empty when it has more than ``max_faces`` faces."""
    source = entry.noisy if entry.clean is None else entry.clean
    vertices, faces = load_mesh(source)
    if max_faces is not None and len(faces) > max_faces:
        return []
    if entry.clean is None:
        identity = {"noisy": str(entry.noisy)}
        return [Case(entry.testset, entry.name, None, None, vertices, faces, None, identity)]
    kind = mesh_kind(entry.name, entry.clean, vertices, faces, kinds)
    if entry.noisy is not None:
        noisy, noisy_faces = load_mesh(entry.noisy)
        try:
            check_pair(noisy, noisy_faces, vertices, faces, source=entry.noisy)
        except MeshError as exc:
            raise MeshError(entry.noisy, f"cannot be scored against {entry.clean}: {exc}") from None
        identity = {"clean": str(entry.clean), "noisy": str(entry.noisy)}
        return [Case(entry.testset, entry.name, None, kind, noisy, faces, vertices, identity)]
    clean, _ = normalize_scale(vertices, source=entry.clean)
    cases = []
    for level in entry.levels:
        s = noise_seed(seed, entry.name, entry.noise, level)
        noisy = noisy_copy(clean, faces, entry.noise, level, s, direction)
        identity = {"clean": str(entry.clean), "level": level, "seed": s, "direction": direction}
        if entry.noise != "gaussian":  # Gaussian identities stay as they were, so stored results are reused
            identity["noise"] = entry.noise
        cases.append(Case(entry.testset, entry.name, level, kind, noisy, faces, clean, identity))
    return cases
