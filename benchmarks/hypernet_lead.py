"""What the hypernetwork adds, from the zoo's own records: hyper_md against its controls on the same stage 1.

Run: ``python benchmarks/hypernet_lead.py [--evaluate runs/evaluate/wide] [--out docs/hypernetwork.md]``
(reads ``zoo/index.json`` and, where they exist, the result records of an ``evaluate`` run folder; trains and
denoises nothing, so it takes a second).

Issue #12 asks for ``hyper_md`` ahead of ``hyper_md_no_hypernet`` (N_D alone) by 0.3 degrees on the synthetic tables.
That gap mixes the category candidates and N_M's offsets with plain extra training of the head, so each group of
rows below holds, on one stage 1 (one N_D):

* ``hyper_md``: the full model (candidates + N_M, stages 2 and 3);
* ``control``: ``gcn_denoiser_head_retrained``, N_D's own head trained on for as many epochs over the same features
  (no candidates, no N_M): what the head's extra training alone buys;
* ``N_D alone``: ``hyper_md_no_hypernet`` (or ``gcn_denoiser``, the same network), nothing trained after stage 1.

Columns, all in degrees of mean E_a:

* ``held-out``: the 24 held-out training cases (6 meshes x 4 noise settings) with the group's schedule, and in
  brackets its network alone (no refinement), from each entry's ``schedule_validation``. Rows measured with another
  model's schedule (``publish --retune --schedule-from``) say so; where a row searched its own schedule the
  comparison favours it slightly.
* ``ahead``: this row's held-out E_a minus hyper_md's (positive: hyper_md is better), and ``won``: on how many of
  the 24 cases hyper_md's E_a is lower, with the standard error of the mean paired per-case difference (present
  when both rows recorded their per-case results under the same schedule), and in %: the geometric mean of the
  per-case ratios (row / hyper_md) minus 1, which weighs every case alike. The mean E_a does not: one held-out mesh,
  dragon (a 25k-face Stanford dragon, 15-21 degrees at every noise setting where the others are at 1-8), holds about
  half of it. The per-case spread is not the spread between training seeds; no reseeded run has been measured.
* ``synthetic``: the test set's synthetic table (6 meshes x 3 Gaussian levels, simple / complex means) from the
  evaluate run's records, when all 18 records of the row exist for its current file and schedule, and ``ahead``
  there: the mean of the two averages minus hyper_md's (the issue's measure); ``pairs``: the 5 published pairs (the
  entry's ``mean_E_a``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from hypermd import zoo  # noqa: E402
from hypermd.inference import Schedule  # noqa: E402

#: (stage 1, head data, hyper_md, control, N_D alone); None where the zoo has no such row.
GROUPS: list[tuple[str, str, str, str | None, str | None]] = [
    ("cpu preset (wide_cpu)", "300k features", "hyper_md.wide_cpu", None, "hyper_md_no_hypernet.wide_cpu"),
    ("mid, continued once (wide_mid_long)", "300k", "hyper_md.wide_mid_long", "gcn_denoiser_head_retrained.wide_mid_long",
     "hyper_md_no_hypernet.wide_mid_long"),
    ("mid, continued twice (wide_mid_long2)", "300k; control 4x epochs", "hyper_md.wide_mid_long2",
     "gcn_denoiser_head_retrained.wide_mid_long2_head4x", "hyper_md_no_hypernet.wide_mid_long2"),
    ("mid, continued twice", "600k", "hyper_md.wide_mid_long2_data2x", None, "hyper_md_no_hypernet.wide_mid_long2"),
    ("mid, continued twice", "1.28M (all, 1 copy)", "hyper_md.wide_mid_long2_dataall",
     "gcn_denoiser_head_retrained.wide_mid_long2_dataall", "hyper_md_no_hypernet.wide_mid_long2"),
    ("mid, continued twice", "2.56M (all, 2 copies)", "hyper_md.wide_mid_long2_copies2",
     "gcn_denoiser_head_retrained.wide_mid_long2_copies2", "hyper_md_no_hypernet.wide_mid_long2"),
    ("mid, continued on 2 copies (wide_mid_copies2)", "2.56M (all, 2 copies)", "hyper_md.wide_mid_copies2",
     "gcn_denoiser_head_retrained.wide_mid_copies2", "hyper_md_no_hypernet.wide_mid_copies2"),
    ("mid, continued on 3 copies (wide_mid_copies3)", "3.83M (all, 3 copies)", "hyper_md.wide_mid_copies3",
     None, "hyper_md_no_hypernet.wide_mid_copies3"),
    ("mid, then new noise every epoch (wide_mid_fresh)", "3.83M (all, 3 copies)", "hyper_md.wide_mid_fresh",
     None, "hyper_md_no_hypernet.wide_mid_fresh_cont6"),
    ("mid, new noise for 24 epochs more (wide_mid_fresh7)", "3.83M (all, 3 copies)", "hyper_md.wide_mid_fresh7",
     None, "hyper_md_no_hypernet.wide_mid_fresh7"),
    ("mid, distance^1.25 loss (wide_mid_p125; the default's N_D)", "3.83M (all, 3 copies)", "hyper_md.wide_mid_p125",
     "gcn_denoiser_head_retrained.wide_mid_p125", "hyper_md_no_hypernet.wide_mid_cont8_p125"),
    ("mid, distance^1.25 loss (wide_mid_p125_300k, Table 3)", "300k", "hyper_md.wide_mid_p125_300k",
     "gcn_denoiser_head_retrained.wide_mid_p125_300k", "hyper_md_no_hypernet.wide_mid_cont8_p125"),
]

#: More rows of a group, by its hyper_md: (role, zoo name).
EXTRA: dict[str, list[tuple[str, str]]] = {
    "hyper_md.wide_mid_copies2": [("control, seed 1", "gcn_denoiser_head_retrained.wide_mid_copies2_seed1")],
    # Table 3's head ablations on the default's N_D (zoo/train_zoo_wide_mid_p125_ablation.sh): N_M without one of
    # its angles, the candidates without one of their two levels of grouping.
    # At the default's own head data (all 3.83M features; FULL=1 bash zoo/train_zoo_wide_mid_p125_ablation.sh): the two
    # one-stage ablations (the candidates alone, N_M alone); the angle ablations are the 300k group's.
    "hyper_md.wide_mid_p125": [
        ("w/o coarse", "hyper_md_no_coarse.wide_mid_p125"),
        ("w/o fine", "hyper_md_no_fine.wide_mid_p125"),
    ],
    "hyper_md.wide_mid_p125_300k": [
        ("w/o alpha^n", "hyper_md_no_alpha_n.wide_mid_p125_300k"),
        ("w/o alpha^g", "hyper_md_no_alpha_g.wide_mid_p125_300k"),
        ("w/o coarse", "hyper_md_no_coarse.wide_mid_p125_300k"),
        ("w/o fine", "hyper_md_no_fine.wide_mid_p125_300k"),
    ],
}


def _rows(full: str, control: str | None, alone: str | None) -> list[tuple[str, str]]:
    """The group's (role, name) rows after hyper_md, leaving out the roles it has no model for."""
    rows = [("control", control), *EXTRA.get(full, []), ("N_D alone", alone)]
    return [(role, name) for role, name in rows if name is not None]


def held_out(entry: zoo.ZooEntry) -> dict[str, Any] | None:
    """Held-out mean E_a, network alone, per-case E_a and where the schedule came from; None if not recorded."""
    record = entry.metrics.get("schedule_validation")
    if not record:
        return None
    mean = record.get("chosen_mean_E_a")
    if mean is None and record.get("best"):
        mean = record["best"][0]["mean_E_a"]  # older searched entries: the chosen setting heads the list
    if mean is None:
        return None
    alone = record.get("without_refinement") or {}
    iterations = str(entry.denoise.get("iterations"))
    cases = {(c["mesh"], c["kind"], c["level"]): c["E_a"] for c in record.get("chosen_per_case") or []}
    how = record.get("how", "")
    source = how.split(";")[0].removeprefix("taken from ") if how.startswith("taken from") else "own search"
    return {"mean": float(mean), "alone": alone.get(iterations), "cases": cases, "source": source,
            "schedule": Schedule.from_mapping(entry.denoise).asdict()}


def synthetic(entry: zoo.ZooEntry, run_dir: Path) -> dict[str, float] | None:
    """Simple / complex means of the synthetic table from ``run_dir``'s records of this file and schedule."""
    folder = run_dir / "results" / "synthetic"
    if not folder.is_dir():
        return None
    by_kind: dict[str, list[float]] = {}
    cases = sorted(p for p in folder.iterdir() if p.is_dir())
    for case in cases:
        path = case / f"{entry.name}.json"
        if not path.exists():
            return None
        record = json.loads(path.read_text())
        method = record.get("identity", {}).get("method", {})
        schedule = method.get("schedule") or {}
        if method.get("sha256") != entry.sha256 or any(entry.denoise.get(k) != v for k, v in schedule.items()):
            return None  # measured on another file or schedule than the entry has now
        by_kind.setdefault(record["kind"], []).append(float(record["E_a"]))
    if not cases:
        return None
    return {kind: sum(v) / len(v) for kind, v in by_kind.items()}


def paired(a: dict, b: dict) -> tuple[int, int, float, float] | None:
    """Cases where ``a`` is lower, cases compared, standard error of the mean difference a - b, and the geometric
    mean of the per-case ratios b / a minus 1 (b's relative excess over a, every case weighted alike)."""
    keys = sorted(set(a) & set(b))
    if len(keys) < 2 or len(keys) != len(a) or len(keys) != len(b):
        return None
    d = [a[k] - b[k] for k in keys]
    mean = sum(d) / len(d)
    sd = math.sqrt(sum((x - mean) ** 2 for x in d) / (len(d) - 1))
    relative = math.exp(sum(math.log(b[k] / a[k]) for k in keys) / len(keys)) - 1.0
    return sum(x < 0 for x in d), len(d), sd / math.sqrt(len(d)), relative


def _f(value: float | None, digits: int = 3) -> str:
    return "–" if value is None else f"{value:.{digits}f}"


def table(run_dir: Path) -> str:
    found = zoo.entries()
    lines = [
        "| stage 1 | head data | role | model | held-out (net alone) | ahead | won | synthetic simple / complex | ahead | pairs |",
        "|---|---|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    missing = []
    for stage1, data, full, control, alone in GROUPS:
        if full not in found:
            missing.append(full)
            continue
        first = held_out(found[full])
        first_syn = synthetic(found[full], run_dir)
        for role, name in [("hyper_md", full), *_rows(full, control, alone)]:
            if name not in found:
                missing.append(name)
                continue
            entry = found[name]
            row = held_out(entry)
            lead = won = syn_lead = "–"
            if row is not None and first is not None and name != full:
                lead = f"{row['mean'] - first['mean']:+.3f}"
                if first["schedule"] == row["schedule"]:
                    stats = paired(first["cases"], row["cases"])
                    if stats is not None:
                        won = f"{stats[0]}/{stats[1]} (±{stats[2]:.3f}; {100 * stats[3]:+.1f} %)"
                else:
                    lead += " (other schedule)"
            syn = synthetic(entry, run_dir)
            syn_text = "–" if not syn else f"{_f(syn.get('simple'), 2)} / {_f(syn.get('complex'), 2)}"
            if syn and first_syn and name != full and set(syn) == set(first_syn):
                syn_lead = f"{(sum(syn.values()) - sum(first_syn.values())) / len(syn):+.2f}"
            where = "" if row is None or row["source"] in ("own search", full) else f", schedule of {row['source']}"
            alone_text = "–" if row is None else f"{row['mean']:.3f} ({_f(row['alone'])})"
            pairs = entry.metrics.get("mean_E_a")
            lines.append(
                f"| {stage1} | {data} | {role} | `{name}`{where} | {alone_text} | {lead} | {won} | {syn_text} | "
                f"{syn_lead} | {_f(pairs, 2)} |"
            )
    if missing:
        lines += ["", "Not in the zoo (rows left out): " + ", ".join(f"`{m}`" for m in missing)]
    return "\n".join(lines)


def breakdown() -> str:
    """hyper_md's held-out lead per held-out mesh and per noise setting, for every paired comparison."""
    found = zoo.entries()
    rows = []
    for _, data, full, control, alone in GROUPS:
        first = held_out(found[full]) if full in found else None
        for role, name in _rows(full, control, alone):
            row = held_out(found[name]) if name in found else None
            if first is None or row is None or first["schedule"] != row["schedule"] or paired(first["cases"], row["cases"]) is None:
                continue
            rows.append((f"`{full}` over {role} (`{name}`)", {k: row["cases"][k] - first["cases"][k] for k in first["cases"]}))
    if not rows:
        return ""
    meshes = list(dict.fromkeys(k[0] for k in rows[0][1]))
    noises = sorted({(k[1], k[2]) for k in rows[0][1]})
    head = [*meshes, *(f"{kind} {level:g}" for kind, level in noises)]
    lines = ["| comparison | " + " | ".join(head) + " |", "|---|" + "---:|" * len(head)]
    for label, diff in rows:
        cells = []
        for mesh in meshes:
            v = [d for k, d in diff.items() if k[0] == mesh]
            cells.append(f"{sum(v) / len(v):+.3f}")
        for kind, level in noises:
            v = [d for k, d in diff.items() if (k[1], k[2]) == (kind, level)]
            cells.append(f"{sum(v) / len(v):+.3f}")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--evaluate", type=Path, default=Path("runs/evaluate/wide"), help="evaluate run folder with the test records")
    parser.add_argument("--out", type=Path, help="also write the table to this Markdown file (between its markers)")
    args = parser.parse_args(argv)
    text = table(args.evaluate)
    more = breakdown()
    if more:
        text += "\n\nHeld-out lead (row's E_a minus hyper_md's, same schedule) per held-out mesh and noise setting:\n\n" + more
    print(text)
    if args.out is not None:
        begin, end = "<!-- hypernet_lead table -->", "<!-- end hypernet_lead table -->"
        page = args.out.read_text() if args.out.exists() else f"{begin}\n{end}\n"
        if begin not in page or end not in page:
            print(f"error: {args.out} has no {begin} ... {end} markers", file=sys.stderr)
            return 2
        head, rest = page.split(begin, 1)
        args.out.write_text(f"{head}{begin}\n{text}\n{end}{rest.split(end, 1)[1]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
