"""Mesh reading and writing that never reorders, merges or drops anything.

Noisy and clean meshes of a data set correspond vertex for vertex and face for
face, so the loader must keep the file's order exactly. trimesh is used with
``process=False`` (no merging of duplicate vertices, no removal of unreferenced
or degenerate elements) and ``maintain_order=True`` (no re-indexing of OBJ
vertices that carry texture coordinates or normals). Polygons are triangulated
as fans by trimesh. Supported formats: OBJ, OFF, PLY, STL (STL stores a
triangle soup: every face gets its own three vertices, in file order).

Before trimesh parses a file, its first bytes are checked against the
suffix, so a file in the wrong format gets the real reason (gzip or zip
data, PLY bytes named ``.obj``, binary data in a text format, a binary STL
whose header promises more or fewer triangles than the file holds) rather
than a parser's accident; an OBJ face with index 0 (OBJ counts from 1, so
the file was written 0-based) is an error naming the line.

Writing is lossless for float64 in OBJ and OFF (every coordinate printed as
Python's shortest round-trip ``repr``) and in PLY (binary float64; trimesh's own PLY writer would store float32), so
``load_mesh(save_mesh(v)) == v`` bit for bit at any scale; STL stores
float32, so a coordinate that float32 cannot hold (beyond +-3.4e38, or so
small that it would become 0) is refused there.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np
import trimesh

from .errors import MeshError
from .validate import check_mesh

SUPPORTED_SUFFIXES = (".obj", ".off", ".ply", ".stl")


def load_mesh(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a triangle mesh, keeping vertex and face order exactly.

    Parameters
    ----------
    path
        An ``.obj``, ``.off``, ``.ply`` or ``.stl`` file.

    Returns
    -------
    vertices : (V, 3) float64
    faces : (F, 3) int64

    Raises
    ------
    MeshError
        Missing or unreadable file, unsupported suffix, a file that holds no
        triangles, NaN/Inf coordinates, or face indices out of range.
    """
    path = Path(path)
    if not path.exists():
        raise MeshError(path, "no such file")
    if not path.is_file():
        raise MeshError(path, "not a regular file")
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise MeshError(path, f"unsupported format {suffix!r} (expected one of {', '.join(SUPPORTED_SUFFIXES)})")
    size = path.stat().st_size
    if size == 0:
        raise MeshError(path, "file is empty")
    with open(path, "rb") as fh:
        head = fh.read(_SNIFF_BYTES)
    problem = _sniff(suffix, head, size)
    if problem is not None:
        raise MeshError(path, problem)
    if suffix == ".obj":
        _check_obj_indices(path)
    try:
        mesh = trimesh.load(path, process=False, maintain_order=True, force="mesh", file_type=suffix[1:])
    except Exception as exc:  # trimesh raises many types for malformed files
        raise MeshError(path, f"cannot be read as a {suffix[1:].upper()} mesh ({type(exc).__name__}: {exc})") from None
    if not isinstance(mesh, trimesh.Trimesh) or len(getattr(mesh, "faces", ())) == 0:
        raise MeshError(path, "holds no triangle faces (not a surface mesh)")
    vertices = np.asarray(mesh.vertices, dtype=np.float64).copy()
    faces = np.asarray(mesh.faces, dtype=np.int64).copy()
    check_mesh(vertices, faces, source=path)
    return vertices, faces


_SNIFF_BYTES = 1 << 16
_STL_HEADER = 84
_STL_TRIANGLE = 50
#: Bytes that never occur in a text mesh file (NUL and the C0 controls other than tab, newlines, form feed).
_BINARY_BYTES = re.compile(rb"[\x00-\x08\x0e-\x1a\x1c-\x1f]")


def _sniff(suffix: str, head: bytes, size: int) -> str | None:
    """Why the first bytes of a file cannot be a mesh of ``suffix``, or None if they may be."""
    name = suffix[1:].upper()
    if head.startswith(b"\x1f\x8b"):
        return f"holds gzip-compressed data, not a plain {name} file (decompress it first)"
    if head.startswith(b"PK\x03\x04"):
        return f"holds a zip archive, not a {name} file"
    if head.startswith(b"ply") and suffix != ".ply":
        return f"holds PLY data but is named {suffix} (rename it to .ply)"
    if suffix == ".ply":
        return None if head.startswith(b"ply") else "not a PLY file (it does not start with the line 'ply')"
    if suffix == ".stl":
        return _sniff_stl(head, size)
    # OBJ and OFF are text
    if _BINARY_BYTES.search(head):
        return f"holds binary data, not a text {name} file"
    if suffix == ".off":
        text = head.decode("utf-8", errors="replace")
        first = next((line.split()[0] for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")), "")
        if not first.upper().endswith("OFF"):
            return f"not an OFF file (its first line should be 'OFF', found {first[:20]!r})"
    return None


def _sniff_stl(head: bytes, size: int) -> str | None:
    if size >= _STL_HEADER:
        count = int.from_bytes(head[80:84], "little")
        expected = _STL_HEADER + _STL_TRIANGLE * count
        if expected == size:
            return None
    if head.lstrip().lower().startswith(b"solid") and not _BINARY_BYTES.search(head):
        return None  # ASCII STL
    if size < _STL_HEADER:
        return f"too short for a binary STL ({size} bytes, the header alone is {_STL_HEADER}) and not an ASCII STL"
    return (
        f"binary STL header promises {count} triangles ({expected} bytes) but the file has {size} bytes: "
        "truncated, padded, or not an STL file"
    )


_OBJ_FACE = re.compile(rb"^[ \t]*f[ \t]+(.*)$", re.MULTILINE)


def _check_obj_indices(path: Path) -> None:
    """Refuse an OBJ face index that is 0 (OBJ counts from 1: the writer counted from 0) or past the last vertex.

    Both would otherwise reach trimesh, which shifts a 0 to -1 (the last
    vertex: silently scrambled connectivity) and fails on the other with an
    IndexError; here the message names the line. Negative (relative) indices
    are left to trimesh.
    """
    data = path.read_bytes()
    n_vertices = len(_OBJ_VERTEX.findall(data))
    for match in _OBJ_FACE.finditer(data):
        for token in match.group(1).split():
            head = token.split(b"/", 1)[0]
            try:
                index = int(head)
            except ValueError:
                continue  # trimesh reports what it cannot parse
            if index == 0 or index > n_vertices:
                line = data.count(b"\n", 0, match.start()) + 1
                what = (
                    "face index 0 (OBJ vertex indices start at 1; was the file written 0-based?)"
                    if index == 0
                    else f"face index {index} but the file has {n_vertices} vertices"
                )
                raise MeshError(path, f"line {line}: {what}: {match.group(0).strip().decode('utf-8', errors='replace')[:60]!r}")


_OBJ_VERTEX = re.compile(rb"^[ \t]*v[ \t]", re.MULTILINE)


#: float32 range that STL can store without turning a coordinate into inf or 0.
_FLOAT32_MAX = float(np.finfo(np.float32).max)
_FLOAT32_TINY = float(np.finfo(np.float32).smallest_subnormal)


def _obj_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    lines = ["# written by hypermd (coordinates round-trip exactly)"]
    lines += ["v %r %r %r" % tuple(row) for row in vertices.tolist()]
    lines += ["f %d %d %d" % tuple(row) for row in (faces + 1).tolist()]
    return "\n".join(lines) + "\n"


def _off_text(vertices: np.ndarray, faces: np.ndarray) -> str:
    lines = ["OFF", f"{len(vertices)} {len(faces)} 0"]
    lines += ["%r %r %r" % tuple(row) for row in vertices.tolist()]
    lines += ["3 %d %d %d" % tuple(row) for row in faces.tolist()]
    return "\n".join(lines) + "\n"


def _ply_bytes(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    """Binary little-endian PLY with float64 (``double``) coordinates (trimesh writes float32)."""
    header = (
        "ply\nformat binary_little_endian 1.0\ncomment written by hypermd\n"
        f"element vertex {len(vertices)}\nproperty double x\nproperty double y\nproperty double z\n"
        f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )
    rows = np.empty(len(faces), dtype=[("n", "u1"), ("i", "<i4", (3,))])
    rows["n"] = 3
    rows["i"] = faces
    return header.encode("ascii") + np.ascontiguousarray(vertices, dtype="<f8").tobytes() + rows.tobytes()


def save_mesh(path: str | os.PathLike, vertices: np.ndarray, faces: np.ndarray) -> None:
    """Write a triangle mesh in the order given (format from the suffix).

    The file is written to a temporary name beside ``path`` and renamed, so an
    interrupted write never leaves a truncated mesh under ``path``.

    Parameters
    ----------
    path
        Destination ``.obj``, ``.off``, ``.ply`` or ``.stl``.
    vertices : (V, 3) float
    faces : (F, 3) int
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUPPORTED_SUFFIXES:
        raise MeshError(path, f"unsupported format {suffix!r} (expected one of {', '.join(SUPPORTED_SUFFIXES)})")
    check_mesh(vertices, faces, source=path)
    from ..atomic import atomic_write

    v = np.asarray(vertices, dtype=np.float64)
    f = np.asarray(faces, dtype=np.int64)
    if suffix == ".obj":
        data: str | bytes = _obj_text(v, f)
    elif suffix == ".off":
        data = _off_text(v, f)
    elif suffix == ".ply":
        data = _ply_bytes(v, f)
    else:
        if suffix == ".stl":
            magnitude = np.abs(v)
            if (magnitude > _FLOAT32_MAX).any() or ((magnitude > 0) & (magnitude < _FLOAT32_TINY)).any():
                raise MeshError(path, "STL stores float32: coordinates beyond +-3.4e38 or below 1.4e-45 in magnitude cannot be written (use .ply or .obj)")
        data = trimesh.Trimesh(v, f, process=False).export(file_type=suffix[1:])
    atomic_write(path, data)
