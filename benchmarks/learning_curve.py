"""Learning curves: validation E_a of stage 1 against CPU-minutes, for several fit runs.

    python benchmarks/learning_curve.py runs/curve/cpu runs/curve/mid --out docs/learning_curve.png
    python benchmarks/learning_curve.py runs/curve/cpu runs/curve/mid --continued runs/curve/mid_cont runs/curve/mid --out ...

Each run directory is a ``fit`` run (``experiment=learning_curve`` makes them);
its TensorBoard events under ``tensorboard/stage1`` give ``val/angle`` (the mean
E_a in degrees of the held-out meshes' validation patches) at every epoch, and
``train/cpu_minutes`` (the process's CPU time, all sessions of a resumed run)
where the run logged it. A run from before that tag existed needs a
``cpu_time.json`` beside it, ``{"cpu_seconds": S, "step": N}``: the process's CPU
time (``ps -o time``) read when it had done N optimizer steps; every step costs
the same work, so step k is placed at ``k / N * S``; with ``"resumed_from_step"``
and ``"cpu_seconds_at_resume"`` the CPU time a resumed session logs is offset by
what the session before it had used. Prints a table (preset,
epochs, patches seen, CPU-minutes, E_a) and draws the curves.

``--continued RUN PARENT``: RUN is a new stage 1 started from PARENT's final
N_D (``init_from=``, e.g. a warm restart of the schedule); its CPU-minutes and
patches are counted after PARENT's, and it is drawn dashed in PARENT's colour.
PARENT may itself be an earlier ``--continued`` RUN (drawn dotted, a third generation dash-dot, later ones dash-dot-dot).
A RUN of another preset than PARENT's line (its N_D widened from PARENT's, ``init_widen=true``) is a
line of its own, solid in a new colour, labelled as grown from that preset; its continuations follow it.
``--note RUN TEXT`` adds a remark to RUN's legend entry and table row.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def read_curve(run: Path) -> dict:
    """``{"label", "steps", "angle", "cpu_minutes", "batch"}`` of one run's stage 1, validation points in step order."""
    points: dict[int, dict[str, float]] = {}
    events = sorted((run / "tensorboard" / "stage1").glob("events.out.tfevents.*"))
    if not events:
        raise SystemExit(f"{run}: no TensorBoard events under tensorboard/stage1")
    for path in events:
        acc = EventAccumulator(str(path), size_guidance={"scalars": 0})
        acc.Reload()
        tags = acc.Tags()["scalars"]
        for tag, key in (("val/angle", "angle"), ("train/cpu_minutes", "cpu")):
            if tag in tags:
                for event in acc.Scalars(tag):
                    points.setdefault(event.step, {})[key] = event.value
    steps = sorted(s for s, p in points.items() if "angle" in p)
    cpu = [points[s].get("cpu") for s in steps]
    record = run / "cpu_time.json"
    if record.exists() and "resumed_from_step" in json.loads(record.read_text()):
        # A run resumed from a checkpoint older than the tag logs its CPU time from 0: add what came before.
        known = json.loads(record.read_text())
        offset = float(known["cpu_seconds_at_resume"]) / 60.0
        cpu = [c + offset if c is not None and s > int(known["resumed_from_step"]) else c for s, c in zip(steps, cpu)]
    if any(c is None for c in cpu):
        if not record.exists():
            raise SystemExit(f"{run}: no train/cpu_minutes logged and no {record.name} to place the steps")
        known = json.loads(record.read_text())
        per_step = float(known["cpu_seconds"]) / float(known["step"]) / 60.0
        cpu = [c if c is not None else s * per_step for s, c in zip(steps, cpu)]
    config = run / ".hydra" / "config.yaml"
    batch, label = 256, run.name
    if config.exists():
        import yaml

        cfg = yaml.safe_load(config.read_text())
        batch = int(cfg["data"]["batch_size"])
        label = cfg["model"]["kwargs"].get("preset", run.name)
    return {"label": label, "steps": steps, "angle": [points[s]["angle"] for s in steps], "cpu_minutes": cpu, "batch": batch}


def continued(run: Path, parent: dict) -> dict:
    """``read_curve(run)`` placed after ``parent``'s curve: its steps and CPU-minutes offset by the parent's last."""
    curve = read_curve(run)
    last_step, last_cpu = parent["steps"][-1], parent["cpu_minutes"][-1]
    placed = {
        **curve,
        "steps": [last_step + s for s in curve["steps"]],
        "cpu_minutes": [last_cpu + c for c in curve["cpu_minutes"]],
    }
    root = parent.get("parent", parent["label"])  # the preset whose colour the line of continuations takes
    if curve["label"] != root:  # grown into another preset (init_widen=true): a line of its own, named after both
        return {**placed, "grown_from": root}
    generation = parent.get("generation", 0) + 1  # a continuation of a continuation: 2
    label = f"{curve['label']}, continued" + (f" x{generation}" if generation > 1 else "")
    return {**placed, "label": label, "parent": root, "generation": generation}


def plot_label(curve: dict) -> str:
    """``mid preset``, ``mid preset, continued``, ``mid preset, continued x2``, ``large preset, grown from mid's last``
    (a continuation whose own preset differs: its N_D was widened from the parent's), then the run's ``--note`` if any."""
    note = f" ({curve['note']})" if curve.get("note") else ""
    if "grown_from" in curve:
        return f"{curve['label']} preset, grown from {curve['grown_from']}'s last{note}"
    if "parent" not in curve:
        return f"{curve['label']} preset{note}"
    again = f" x{curve['generation']}" if curve["generation"] > 1 else ""
    return f"{curve['parent']} preset, continued{again}{note}"


#: Line styles of continuations by generation (1: dashed, 2: dotted, 3: dash-dot, 4 and later: dash-dot-dot).
CONTINUED_STYLES = ("--", ":", "-.", (0, (3, 1, 1, 1, 1, 1)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--out", type=Path, help="PNG of the curves (needs matplotlib)")
    parser.add_argument("--continued", nargs=2, action="append", type=Path, default=[], metavar=("RUN", "PARENT"),
                        help="RUN continues PARENT's stage 1 (PARENT must be one of the runs)")
    parser.add_argument("--note", nargs=2, action="append", default=[], metavar=("RUN", "TEXT"),
                        help="a remark for RUN's legend entry and table row (e.g. that it validates on other patches)")
    args = parser.parse_args()
    curves = [read_curve(run) for run in args.runs]
    by_run = dict(zip(args.runs, curves))
    for run, parent in args.continued:
        if parent not in by_run:
            raise SystemExit(f"--continued {run} {parent}: {parent} is not one of the runs")
        curves.append(continued(run, by_run[parent]))
        by_run[run] = curves[-1]  # a later --continued may continue this one
    for run, text in args.note:
        if Path(run) not in by_run:
            raise SystemExit(f"--note {run}: not one of the runs or --continued runs")
        by_run[Path(run)]["note"] = text
    print("| preset | validations | patches seen (M) | CPU-minutes | val E_a first | val E_a best | val E_a last |")
    print("|---|---|---|---|---|---|---|")
    for c in curves:
        seen = c["steps"][-1] * c["batch"] / 1e6
        print(
            f"| {c['label']}{', grown from ' + c['grown_from'] if c.get('grown_from') else ''}"
            f"{' (' + c['note'] + ')' if c.get('note') else ''} | {len(c['steps'])} | {seen:.2f} | {c['cpu_minutes'][-1]:.0f} | "
            f"{c['angle'][0]:.2f} | {min(c['angle']):.2f} | {c['angle'][-1]:.2f} |"
        )
    for c in curves:
        print(f"\n{c['label']}: CPU-min -> val E_a")
        print("  " + ", ".join(f"{m:.0f}: {a:.2f}" for m, a in zip(c["cpu_minutes"], c["angle"])))
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=120)
        colours = {}
        for c in curves:
            style = {"color": colours[c["parent"]], "linestyle": CONTINUED_STYLES[min(c["generation"], len(CONTINUED_STYLES)) - 1]} if "parent" in c else {}
            (line,) = ax.plot(c["cpu_minutes"], c["angle"], marker="o", markersize=3, label=plot_label(c), **style)
            colours.setdefault(c["label"], line.get_color())
        ax.set_xlabel("stage-1 training CPU-minutes")
        ax.set_ylabel("validation E_a (degrees, patches of held-out meshes)")
        ax.set_title("Learning curves: mixed source, wide noise (Gaussian 0.1-0.7, impulsive 10-60 %)", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        fig.tight_layout()
        args.out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(args.out)
        print(f"\nwrote {args.out}")


if __name__ == "__main__":
    main()
