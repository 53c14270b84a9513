"""Folder mode of ``python -m hypermd.denoise``: many meshes with one loaded model, one progress bar, a summary CSV.

``python -m hypermd.denoise DIR_OR_GLOB --output-dir OUT [--clean-dir CLEAN]``
denoises every mesh file (obj, off, ply, stl) of a folder, or those a shell
pattern (``'scans/*.ply'``, quoted) matches, into ``OUT`` under the same file
name and format. A file that cannot be read or denoised is reported on one
line (the messages of :mod:`hypermd._cli`) and skipped; the rest go on, and
the exit code is 2 when any failed. ``OUT/summary.csv`` gets one row per
file: ``file, faces, noise, model, seconds, iterations, E_a, error`` (``noise``: the input's
:func:`~hypermd.geometry.estimate_noise`; ``model``: the denoiser that ran, a route's pick; ``E_a``, in degrees
against the mesh of ``CLEAN`` with the same stem, only with ``--clean-dir``).
"""

from __future__ import annotations

import csv
import glob
import sys
from pathlib import Path
from typing import Any

from ._cli import EXIT_BAD_INPUT, check_output_folder, describe, fail

SUMMARY = "summary.csv"
COLUMNS = ("file", "faces", "noise", "model", "seconds", "iterations", "E_a", "error")


def is_many(path: str) -> bool:
    """Whether an INPUT names many meshes: an existing folder, or a shell pattern that is not itself a file name."""
    return Path(path).is_dir() or (glob.has_magic(path) and not Path(path).is_file())


def mesh_files(pattern: str) -> list[Path]:
    """The mesh files of a folder (not recursive) or of a shell pattern, sorted; refuses an empty selection."""
    from .geometry.io import SUPPORTED_SUFFIXES

    if Path(pattern).is_dir():
        found = [p for p in Path(pattern).iterdir() if p.is_file() and p.suffix.lower() in SUPPORTED_SUFFIXES]
        where = f"folder {pattern!r}"
    else:
        found = [Path(p) for p in glob.glob(pattern) if Path(p).is_file()]
        where = f"pattern {pattern!r}"
    if not found:
        fail(f"{where}: no mesh files (obj, off, ply, stl)")
    return sorted(found)


def _clean_twin(clean_dir: Path, stem: str) -> Path | None:
    from .geometry.io import SUPPORTED_SUFFIXES

    for suffix in SUPPORTED_SUFFIXES:
        for candidate in (clean_dir / f"{stem}{suffix}", clean_dir / f"{stem}{suffix.upper()}"):
            if candidate.is_file():
                return candidate
    return None


def prepare_output_dir(output_dir: str, files: list[Path]) -> Path:
    """Create ``output_dir`` (its parent must exist) and refuse one where an output would replace an input."""
    out = Path(output_dir)
    if out.exists() and not out.is_dir():
        fail(f"--output-dir {output_dir}: is a regular file, not a folder")
    if not out.exists():
        check_output_folder(out)  # the parent: exists, is a folder, is writable
        out.mkdir()
    check_output_folder(out / SUMMARY)
    inputs = {p.resolve() for p in files}
    clash = [p for p in files if (out / p.name).resolve() in inputs]
    if clash:
        fail(f"--output-dir {output_dir}: would overwrite the input {clash[0]}; give another folder")
    return out


def denoise_many(args: Any, model: Any, label: str, overrides: dict[str, Any]) -> int:
    """Denoise every file of ``args.input`` into ``args.output_dir``; returns the exit code."""
    from tqdm.auto import tqdm

    from .denoise import denoise, input_levels, pick_side
    from .geometry import MeshError, fit_normalization, load_mesh, save_mesh
    from .metrics import mesh_errors

    files = mesh_files(args.input)
    clean_dir = None
    if args.clean_dir is not None:
        clean_dir = Path(args.clean_dir)
        if not clean_dir.is_dir():
            fail(f"--clean-dir {args.clean_dir}: no such folder")
    out = prepare_output_dir(args.output_dir, files)
    rows: list[dict[str, Any]] = []
    failed = 0
    bar = tqdm(files, desc=f"denoising {len(files)} meshes with {label}", unit="mesh")
    for path in bar:
        row: dict[str, Any] = dict.fromkeys(COLUMNS, "") | {"file": str(path)}
        try:
            vertices, faces = load_mesh(path)
            fit_normalization(vertices, source=str(path))
            row["faces"] = len(faces)
            levels = input_levels(vertices, faces)  # once: the noise column (the Gaussian level) and a route's pick
            runs, _ = pick_side(model, levels)
            try:
                (result, _), report = denoise((vertices, faces), runs, device=args.device, return_report=True, **overrides)
            except MeshError as exc:  # the arrays have no file name; the file has
                raise MeshError(path, exc.problem) from None
            save_mesh(out / path.name, result, faces)
            row.update(seconds=f"{report.seconds:.3f}", iterations=report.iterations, model=label if runs is model else runs.label,
                       noise="" if levels is None else f"{levels['robust']:.3f}")
            if clean_dir is not None:
                twin = _clean_twin(clean_dir, path.stem)
                if twin is None:
                    row["error"] = f"no clean mesh {path.stem}.* in {clean_dir}"
                else:
                    clean, clean_faces = load_mesh(twin)
                    if clean.shape != result.shape:
                        row["error"] = f"{twin}: {len(clean)} vertices, the noisy mesh has {len(result)}; no E_a"
                    else:
                        row["E_a"] = f"{mesh_errors(result, faces, clean, clean_faces, surface=False).E_a:.4f}"
        except (MeshError, ValueError, OSError, KeyError) as exc:
            failed += 1
            row["error"] = describe(exc)
            bar.write(f"error: {describe(exc)}; skipped", file=sys.stderr)
        rows.append(row)
    bar.close()
    with open(out / SUMMARY, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    done = len(files) - failed
    print(f"{out}: {done} of {len(files)} meshes denoised with {label}" + (f", {failed} failed (see above)" if failed else "") + f"; summary {out / SUMMARY}")
    return EXIT_BAD_INPUT if failed else 0


__all__ = ["denoise_many", "is_many", "mesh_files"]
