"""``write_report(run_dir, out_path)``: a Markdown results page (``docs/results.md``) from a finished evaluation run.

The page holds the command that made the run, the machine, every table of
``run_dir/tables`` and a few pictures. The pictures are copied beside the page
(``<out stem>_pictures/``) so the links keep working once the page is
committed without the run directory.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

#: Layouts in page order, with their section titles.
SECTIONS = {
    "table2": "Comparison on synthetic noise (Table 2)",
    "noise_levels": "E_a by noise level",
    "table3": "Ablations (Table 3)",
    "table4": "Denoising time (Table 4)",
    "pairs": "Published noisy/clean pairs",
    "categories": "E_a per facet category (Table 1)",
    "scans": "Real scans",
    "grid_edges": "Oracle tuning at the edge of its grid",
}


def _pictures(run_dir: Path, count: int, scans: int) -> list[Path]:
    """The summary chart, the heatmap and render of the first ``count`` cases (published pairs first), the first ``scans`` scan renders."""
    if count <= 0 and scans <= 0:
        return []  # no pictures asked for: not even the summary chart
    folder = run_dir / "pictures"
    chosen = [folder / "summary_E_a.png"] if (folder / "summary_E_a.png").exists() else []
    heatmaps = sorted(folder.glob("*/*_errors.png"), key=lambda p: (p.parent.name != "published", str(p)))
    for heat in heatmaps[:count]:
        shaded = heat.with_name(heat.name.replace("_errors.png", "_shaded.png"))
        chosen += [p for p in (shaded, heat) if p.exists()]
    return chosen + sorted((folder / "scans").glob("*_shaded.png"))[:scans]


def write_report(run_dir: str | os.PathLike, out_path: str | os.PathLike, pictures: int = 3, scans: int = 3) -> Path:
    """Write the results page of an evaluation run.

    Parameters
    ----------
    run_dir
        Run directory of ``python -m hypermd.evaluate`` (holds ``run.json`` and ``tables/``).
    out_path
        The Markdown file to write, e.g. ``docs/results.md``.
    pictures
        Cases with ground truth whose pictures are copied and shown (besides the summary chart).
    scans
        Real scans whose side-by-side renders are shown (in name order).

    Returns
    -------
    The path written.
    """
    run_dir, out_path = Path(run_dir), Path(out_path)
    run = json.loads((run_dir / "run.json").read_text(encoding="utf-8"))
    machine = run["machine"]
    where = machine["cuda"] or f"CPU, {machine['cpus']} cores, {machine['torch_threads']} torch threads"
    history = run["history"]
    lines = [
        "# Results",
        "",
        "Made by",
        "",
        "```bash",
        run["command"],
        "```",
        "",
        f"on {run['finished']} ({machine['platform']}, {where}, torch {machine['torch']}): "
        f"{run['results']} results, computed in {len(history)} invocation(s) of {sum(h['seconds'] for h in history):.0f} s in all.",
        f"Run directory `{run_dir}`; rerunning the command with `run_dir=` set to it reuses every finished result "
        "and rewrites the tables and this page (where the run's denoised meshes are not on the machine, e.g. a fresh "
        "clone of committed records, add `restore_meshes=true` to redraw the pictures with every method).",
        "",
    ]
    if run["skipped_meshes"]:
        lines += [f"Skipped (over `max_faces`): {', '.join(run['skipped_meshes'])}.", ""]
    for layout, title in SECTIONS.items():
        table = run_dir / "tables" / f"{layout}.md"
        if table.exists():
            lines += [f"## {title}", "", table.read_text(encoding="utf-8").strip(), ""]
    chosen = _pictures(run_dir, pictures, scans)
    if chosen:
        folder = out_path.parent / f"{out_path.stem}_pictures"
        folder.mkdir(parents=True, exist_ok=True)
        lines += ["## Pictures", ""]
        for picture in chosen:
            name = picture.name if picture.parent.name == "pictures" else f"{picture.parent.name}_{picture.name}"
            shutil.copyfile(picture, folder / name)
            lines += [f"![{name}]({folder.name}/{name})", ""]
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    return out_path
