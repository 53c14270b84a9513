"""One-off: the `*.wide_mid_long2*` entries' stage-1 CPU time counts the whole chain of continuations.

Their stage 1 (runs/curve/mid_cont2) continued runs/curve/mid_cont, which continued runs/curve/mid. fit records
only the direct start's own CPU time (``start_cpu_minutes``: mid_cont's 33.1 CPU-minutes), so the 71.0 of the mid
run itself (hyper_md.wide_mid_long's ``start_cpu_minutes``, its first session backfilled) is added here, once.
A head trained on that stage 1 by ``fit stage=[2,3] init_from=runs/curve/mid_cont2/stage1/final.ckpt`` records the
file's own 108.9 CPU-minutes only (the file predates the start record): it gets hyper_md.wide_mid_long2's chain.
The `*.wide_mid_copies2*` entries' stage 1 (runs/curve/mid_cont3_copies2, zoo/train_zoo_wide_mid_copies2.sh) continued
mid_cont2, whose 108.9 CPU-minutes its checkpoint carries, but not mid_cont2's own chain (mid_cont and mid, 104.1): added,
whether the entry took that stage 1 from the file (``from``) or from the stage-1 store (``start`` is mid_cont2).
The `*.wide_mid_copies3*` entries' stage 1 (runs/curve/mid_cont4_copies3, zoo/train_zoo_wide_mid_copies3.sh) continued
mid_cont3_copies2; its checkpoint's start record counts mid_cont3_copies2 and mid_cont2 (178.1 CPU-minutes), but not
mid_cont2's own chain (mid_cont and mid, 104.1): added the same way.
The `*.wide_mid_fresh*` entries' stage 1 (runs/curve/mid_cont5_fresh, zoo/train_zoo_wide_mid_fresh.sh) continued
mid_cont4_copies3; its checkpoint's start record counts mid_cont4_copies3, mid_cont3_copies2 and mid_cont2 (254.1
CPU-minutes), but not mid_cont2's own chain (104.1): added the same way; so for heads on its continuation
runs/curve/mid_cont6_fresh (zoo/train_zoo_wide_mid_fresh.sh hyper_md), whose start record counts mid_cont5_fresh and
that record; and for those on runs/curve/mid_cont7_fresh (stage1_long, hyper_md_long, nd_alone_long), whose start
record counts mid_cont6_fresh and the runs before it back to mid_cont2.
The `*.wide_large*` entries' stage 1 (runs/curve/large_from_mid7, zoo/train_zoo_wide_large.sh) is the `large` preset
grown from mid_cont7_fresh; its checkpoint's start record itemises mid_cont7_fresh and mid_cont6_fresh and lumps the runs
before them back to mid_cont2 (320.7 CPU-minutes), still without mid_cont2's own chain (104.1): added the same way,
whether the entry took that stage 1 from the file (heads) or from the stage-1 store: both itemise mid_cont7_fresh
in ``start_runs``, which is what the script looks for.
So do the `*.wide_mid_n64*` entries (runs/curve/mid_n64_from_mid7, zoo/train_mid_n64.sh: mid_cont7_fresh's N_D continued on
64-facet patches), whose start is mid_cont7_fresh too.
Since stop 31 fit itemises a continued stage 1's chain itself (``start_runs``, saved with every checkpoint): a stage 1
continued from a checkpoint trained after that carries its runs, and only the chains through these older files need
this script.
Run from the repository root: ``python runs/zoo_wide_mid_long2/backfill_start_chain.py``.
"""

import dataclasses

from hypermd import zoo

mid = zoo.entries()["hyper_md.wide_mid_long"].metrics["training"]["stage1"]["start_cpu_minutes"]


STAGE1 = "runs/curve/mid_cont2/stage1/final.ckpt"
STAGE1_COPIES2 = "runs/curve/mid_cont3_copies2/stage1/final.ckpt"
STAGE1_COPIES3 = "runs/curve/mid_cont4_copies3/stage1/final.ckpt"
STAGE1_FRESH = "runs/curve/mid_cont5_fresh/stage1/final.ckpt"
STAGE1_FRESH2 = "runs/curve/mid_cont6_fresh/stage1/final.ckpt"
STAGE1_FRESH3 = "runs/curve/mid_cont7_fresh/stage1/final.ckpt"
chain = zoo.entries()["hyper_md.wide_mid_long2"].metrics["training"]["stage1"]  # mended already


def _add(entry: zoo.ZooEntry, training: dict, stage1: dict, minutes: float) -> zoo.ZooEntry:
    training["stage1"] = stage1
    if training.get("cpu_minutes_total") is not None:
        training["cpu_minutes_total"] += minutes
    return dataclasses.replace(entry, metrics={**entry.metrics, "training": training})


def fix(entry: zoo.ZooEntry) -> zoo.ZooEntry:
    training = dict(entry.metrics["training"])
    stage1 = dict(training["stage1"])
    if "start_chain" in stage1:
        return entry  # already done
    if stage1.get("from") == STAGE1 and "start_cpu_minutes" not in stage1:
        # a head trained from that file (fit stage=[2,3] init_from=...): the file carries only its own CPU time,
        # and its chain is the one of hyper_md.wide_mid_long2's stage 1 (the same file)
        stage1.update(start=chain["start"], start_cpu_minutes=chain["start_cpu_minutes"], start_chain=chain["start_chain"])
        return _add(entry, training, stage1, chain["start_cpu_minutes"])
    if STAGE1_FRESH3 in {run["run"] for run in stage1.get("start_runs", [])}:
        # a stage 1 continued from mid_cont7_fresh (the large N_D, the 64-facet one), taken from its file or from the
        # stage-1 store: its start record counts mid_cont7_fresh and every run back to mid_cont2
        start = stage1.get("start_cpu_minutes", 0.0)
        runs = "runs/curve/mid_cont7_fresh, runs/curve/mid_cont6_fresh, runs/curve/mid_cont5_fresh, " \
            "runs/curve/mid_cont4_copies3, runs/curve/mid_cont3_copies2 and runs/curve/mid_cont2"
        stage1["start_chain"] = f"{runs} ({start:.1f} CPU-min) after {chain['start_chain']}"
        stage1["start_cpu_minutes"] = start + chain["start_cpu_minutes"]
        return _add(entry, training, stage1, chain["start_cpu_minutes"])
    if stage1.get("from") in (STAGE1_FRESH, STAGE1_FRESH2, STAGE1_FRESH3) or stage1.get("start") in (STAGE1_COPIES3, STAGE1_FRESH, STAGE1_FRESH2):
        # stage 1 is mid_cont5_fresh (or a continuation of it): the start record counts every run back to mid_cont2
        start = stage1.get("start_cpu_minutes", 0.0)
        runs = "runs/curve/mid_cont4_copies3, runs/curve/mid_cont3_copies2 and runs/curve/mid_cont2"
        if stage1.get("from") in (STAGE1_FRESH2, STAGE1_FRESH3) or stage1.get("start") in (STAGE1_FRESH, STAGE1_FRESH2):
            runs = "runs/curve/mid_cont5_fresh, " + runs
        if stage1.get("from") == STAGE1_FRESH3 or stage1.get("start") == STAGE1_FRESH2:
            runs = "runs/curve/mid_cont6_fresh, " + runs
        stage1["start_chain"] = f"{runs} ({start:.1f} CPU-min) after {chain['start_chain']}"
        stage1["start_cpu_minutes"] = start + chain["start_cpu_minutes"]
        return _add(entry, training, stage1, chain["start_cpu_minutes"])
    if stage1.get("from") == STAGE1_COPIES3 or stage1.get("start") == STAGE1_COPIES2:
        # stage 1 is mid_cont4_copies3: the start record counts mid_cont3_copies2 and mid_cont2; mid_cont2's chain on top
        start = stage1.get("start_cpu_minutes", 0.0)
        stage1["start_chain"] = f"runs/curve/mid_cont3_copies2 and runs/curve/mid_cont2 ({start:.1f} CPU-min) after {chain['start_chain']}"
        stage1["start_cpu_minutes"] = start + chain["start_cpu_minutes"]
        return _add(entry, training, stage1, chain["start_cpu_minutes"])
    if stage1.get("from") == STAGE1_COPIES2 or stage1.get("start") == STAGE1:
        # stage 1 is mid_cont3_copies2 (taken from its file, or reused from the stage-1 store as N_D alone is): the
        # checkpoint's start record is mid_cont2's own time; mid_cont2's chain comes on top
        stage1["start_chain"] = f"runs/curve/mid_cont2 ({stage1.get('start_cpu_minutes', 0.0):.1f} CPU-min) after {chain['start_chain']}"
        stage1["start_cpu_minutes"] = stage1.get("start_cpu_minutes", 0.0) + chain["start_cpu_minutes"]
        return _add(entry, training, stage1, chain["start_cpu_minutes"])
    stage1["start_chain"] = f"runs/curve/mid_cont ({stage1['start_cpu_minutes']:.1f} CPU-min) after runs/curve/mid ({mid:.1f})"
    stage1["start_cpu_minutes"] += mid
    return _add(entry, training, stage1, mid)


for name in zoo.list("*.wide_mid_long2*") + zoo.list("*.wide_mid_copies2*") + zoo.list("*.wide_mid_copies3*") + zoo.list("*.wide_mid_fresh*") + zoo.list("*.wide_large*") + zoo.list("*.wide_mid_n64*"):
    entry = zoo.update_entry(name, fix)
    print(name, round(entry.metrics["training"]["cpu_minutes_total"], 2), "CPU-min")
