"""``python -m hypermd.evaluate``: the paper's tables for baselines and models side by side (Hydra app, ``conf/evaluate.yaml``).

Examples::

    python -m hypermd.evaluate                                   # noisy + core baselines + the whole zoo
    python -m hypermd.evaluate tune=grid report=docs/results.md  # oracle-tuned baselines, results page
    python -m hypermd.evaluate tune=search report=docs/results.md  # ... each grid axis carried past its end
    python -m hypermd.evaluate methods=[noisy,bnf,mine:outputs/fit/hyper_md/X/model.pt] max_faces=30000
    python -m hypermd.evaluate run_dir=outputs/evaluate/2026-12-12_08-00-00   # resume
    python -m hypermd.evaluate -m tune=none,grid                 # Hydra multirun: one run dir per job
    python -m hypermd.evaluate jobs=4                            # 4 worker processes (hypermd.evaluation.jobs)

Run directory (``run_dir``)::

    run.json                                   command, resolved config, machine, methods, counts
    results/<testset>/<case>/<method>.json     one record per result (hypermd.evaluation.results)
    meshes/<testset>/<case>/<method>.ply       denoised meshes (noisy.ply: the input)
    tables/table2.md table3.md table4.md categories.md pairs.md [scans.md], one CSV per table
    pictures/<testset>/<case>_shaded.png, <case>_errors.png, pictures/summary_E_a.png

A case is one mesh at one noise level (``bunny_0.2``) or one published pair
(``bunny``). Finished (case, method) results are reused when their inputs and
settings are unchanged, so an interrupted run continues where it stopped and
adding a method to a finished run computes only that method.

``jobs=N`` (N >= 2, or ``auto``: one per CPU core) computes the missing
results in N local worker processes first (:mod:`hypermd.evaluation.jobs`);
the run then goes on as a rerun that finds them all stored. ``jobs=1`` (the
default) computes everything in this process, one result after another.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import time
from dataclasses import replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

import hydra
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm.auto import tqdm

from ._resources import conf_dir
from .atomic import exclusive
from .data.sources import resolve_path
from .evaluation.jobs import Settings, compute_units, missing_units, parse_jobs
from .evaluation.methods import resolve_methods
from .evaluation.pictures import summary_plot
from .evaluation.report import write_report
from .evaluation.runner import case_methods, case_pictures, evaluate_case, restore_meshes
from .evaluation.tables import write_tables
from .evaluation.testsets import load_cases, scan_entries, testset_entries, testset_levels

log = logging.getLogger("hypermd.evaluate")


def _plain(node: Any) -> Any:
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else node


def _command() -> str:
    from hydra.core.hydra_config import HydraConfig

    if not HydraConfig.initialized():
        return "hypermd.evaluate.evaluate(cfg)"
    return " ".join(["python -m hypermd.evaluate", *HydraConfig.get().overrides.task])


def _check_matplotlib() -> None:
    """Fail before any work, not after hours of denoising, when the pictures cannot be drawn."""
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        raise ImportError("pictures=true needs matplotlib (pip install 'hypermd[viz]'); or run with pictures=false") from None


def _wants_pictures(cfg: DictConfig, level: float | None) -> bool:
    levels = cfg.picture_levels
    return bool(cfg.pictures) and (level is None or levels is None or any(abs(level - float(x)) < 1e-9 for x in levels))


def picture_methods(methods: list, specs: list[str] | None) -> list:
    """The methods drawn in the case pictures: those of ``methods`` written as in ``specs`` (None: all), in table order."""
    if specs is None:
        return methods
    unknown = [s for s in specs if s not in {m.spec for m in methods}]
    if unknown:
        raise ValueError(f"picture_methods {unknown} are not among methods={[m.spec for m in methods]}")
    return [m for m in methods if m.spec in specs]


def evaluate(cfg: DictConfig) -> dict[str, Any]:
    """Evaluate every method on every test case; write records, meshes, tables, pictures and ``run.json``.

    Returns
    -------
    dict
        ``run_dir``; ``records`` (cases with ground truth) and ``scans``
        (lists of record dicts, :mod:`hypermd.evaluation.results`);
        ``computed`` and ``reused`` counts; ``restored_meshes`` (reused results
        whose lost mesh was recomputed for pictures); ``skipped_meshes`` (over
        ``max_faces``); ``tables`` (layout -> Markdown path); ``pictures``
        (paths); ``seconds``.
    """
    started, start = datetime.now(timezone.utc), time.perf_counter()
    jobs = parse_jobs(cfg.get("jobs", 1))
    if cfg.pictures:
        _check_matplotlib()
    run_dir = Path(cfg.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    methods = resolve_methods(_plain(cfg.methods), cfg.tune, _plain(cfg.tuned_methods), _plain(cfg.grids), cfg.iterations)
    drawn = picture_methods(methods, _plain(cfg.get("picture_methods")))
    drawn_keys = {m.key for m in drawn}
    names = _plain(cfg.meshes)
    entries = [e for name, spec in cfg.testsets.items() for e in testset_entries(name, spec, cfg.levels, names)]
    testsets = {name: testset_levels(spec, cfg.levels) for name, spec in cfg.testsets.items()}
    if cfg.scans:
        entries += scan_entries(cfg.scans_dir, names)
    per_scan = len([m for m in methods if m.kind != "noisy"])
    total = sum(len(e.levels) * (len(methods) if e.clean is not None else per_scan) for e in entries)
    records: list[dict[str, Any]] = []
    scans: list[dict[str, Any]] = []
    pictures: list[Path] = []
    skipped: list[str] = []
    computed = restored = 0
    with tqdm(total=total, desc="evaluate", unit="run", disable=not cfg.progress) as bar:
        pooled = _compute_in_workers(cfg, jobs, entries, methods, run_dir, bar) if jobs > 1 else None
        steps = None if pooled is not None else bar  # the pool has made every step of the bar
        for entry in entries:
            cases = load_cases(entry, int(cfg.seed), cfg.noise_direction, _plain(cfg.kinds), cfg.max_faces)
            if not cases:
                skipped.append(f"{entry.testset}/{entry.name}")
                if steps is not None:
                    steps.update(len(entry.levels) * (len(methods) if entry.clean is not None else per_scan))
                continue
            for case in cases:
                found, new = evaluate_case(case, methods, run_dir, bool(cfg.surface), cfg.device, steps)
                new = [*(pooled or {}).get((case.testset, case.name), []), *new]
                computed += len(new)
                (records if case.clean is not None else scans).extend(found)
                if _wants_pictures(cfg, case.level) and case_methods(case, drawn):
                    force = bool(cfg.redraw_pictures)
                    shown = [r for r in found if r["method"] in drawn_keys]
                    back = restore_meshes(case, drawn, shown, run_dir, cfg.device) if cfg.restore_meshes else []
                    restored += len(back)
                    redraw = bool(new) or bool(back) or force
                    pictures += case_pictures(case, shown, run_dir, cfg.picture_faces, float(cfg.error_max), redraw=redraw, force=force)
    if skipped:
        log.info("skipped (more than max_faces=%s faces): %s", cfg.max_faces, ", ".join(skipped))
    # Two invocations on one run folder (e.g. one per test set, side by side) each write the folder's tables,
    # summary picture, run.json and report from their own records: one at a time, so a report never
    # mixes one invocation's run.json with another's tables and no invocation drops from run.json's history.
    with exclusive(run_dir / ".write.lock"):
        tables = write_tables(run_dir / "tables", records, methods, testsets, scans)
        if cfg.pictures and records:
            pictures.append(summary_plot(run_dir / "pictures" / "summary_E_a.png", records, methods, testsets))
        summary = {
            "run_dir": str(run_dir),
            "records": records,
            "scans": scans,
            "computed": computed,
            "reused": len(records) + len(scans) - computed,
            "restored_meshes": restored,
            "skipped_meshes": skipped,
            "tables": tables,
            "pictures": pictures,
            "seconds": time.perf_counter() - start,
        }
        _write_run(run_dir, cfg, methods, summary, started)
        if cfg.report:
            # pictures=false: no pictures on the page (those in run_dir may be another invocation's methods and test sets)
            write_report(run_dir, resolve_path(cfg.report), **({} if cfg.pictures else {"pictures": 0, "scans": 0}))
    return summary


def _compute_in_workers(cfg: DictConfig, jobs: int, entries: list, methods: list, run_dir: Path, bar: Any) -> dict | None:
    """The missing results computed by up to ``jobs`` worker processes: method keys per (test set, case).

    None (nothing done) when fewer than two results are missing: the serial loop computes those in-process.
    """
    settings = Settings(
        run_dir=run_dir,
        seed=int(cfg.seed),
        direction=cfg.noise_direction,
        kinds=_plain(cfg.kinds),
        max_faces=cfg.max_faces,
        tune=cfg.tune,
        tuned=_plain(cfg.tuned_methods),
        grids=_plain(cfg.grids),
        iterations=cfg.iterations,
        surface=bool(cfg.surface),
        device=cfg.device,
        workers=jobs,
    )
    units, settled = missing_units(entries, methods, settings)
    workers = min(jobs, len(units))
    if workers < 2:
        return None
    log.info("computing %d results in %d worker processes", len(units), workers)
    bar.update(settled)
    return compute_units(units, replace(settings, workers=workers), bar)


def _write_run(run_dir: Path, cfg: DictConfig, methods: list, summary: dict[str, Any], started: datetime) -> None:
    """``run.json``: how the run was made (the latest invocation, and every earlier one of a resumed run)."""
    path = run_dir / "run.json"
    history = json.loads(path.read_text(encoding="utf-8")).get("history", []) if path.exists() else []
    invocation = {
        "command": _command(),
        "started": started.isoformat(timespec="seconds"),
        "finished": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "seconds": summary["seconds"],
        "computed": summary["computed"],
        "reused": summary["reused"],
        **({"restored_meshes": summary["restored_meshes"]} if summary["restored_meshes"] else {}),
        "jobs": parse_jobs(cfg.get("jobs", 1)),
    }
    run = {
        **invocation,
        "results": len(summary["records"]) + len(summary["scans"]),
        "skipped_meshes": summary["skipped_meshes"],
        "machine": {
            "platform": platform.platform(),
            "python": platform.python_version(),
            "torch": torch.__version__,
            "cpus": os.cpu_count(),
            "torch_threads": torch.get_num_threads(),
            "cuda": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None,
        },
        "methods": [{"spec": m.spec, "label": m.label, "key": m.key, "kind": m.kind, "arch": m.arch, "oracle": m.oracle} for m in methods],
        "config": _plain(cfg),
        "history": [*history, invocation],
    }
    path.write_text(json.dumps(run, indent=1, default=str) + "\n", encoding="utf-8")


@hydra.main(config_path=str(conf_dir()), config_name="evaluate", version_base="1.3")
def main(cfg: DictConfig) -> None:
    from ._cli import guard

    summary = guard(lambda: evaluate(cfg))
    restored = f" ({summary['restored_meshes']} of their meshes restored)" if summary["restored_meshes"] else ""
    print(f"{summary['computed']} results computed, {summary['reused']} reused{restored}, in {summary['seconds']:.1f} s; run dir {summary['run_dir']}")
    for layout, path in summary["tables"].items():
        print(f"  {layout}: {path}")


if __name__ == "__main__":
    from ._cli import hydra_entry

    hydra_entry(main)
