"""Learned models against the oracle filters on held-out shapes with irregular connectivity.

Run (from the repository root; one thread each, the parts may run side by side; a part resumes its record):

  OMP_NUM_THREADS=1 python benchmarks/irregular_heldout.py models OUT.json --models NAME [NAME ...] [--connectivity C]
  OMP_NUM_THREADS=1 python benchmarks/irregular_heldout.py filters OUT.json [--connectivity C]
  python benchmarks/irregular_heldout.py table MODELS.json [MODELS.json ...] FILTERS.json [--reference NAME]

(models of several records, e.g. of parts run side by side, join in one table).

Why: the default loses sharp_sphere, bunny and julius, published inputs whose triangulations are far from the
procedural shapes' near-uniform ones (edge-length spread 0.26-0.54 of the mean, 67-85 % of vertices at valence 6;
the generator's 0.08-0.22 and 96-100 %). The probe runs/creased/flip_probe.py flipped the edges of the
curved-and-creased held-out shapes and the default's lead melted (docs/error_classes.md). This benchmark makes that
a held-out set to choose training data on, never reading the test set: the six curved-and-creased shapes
(:func:`hypermd.publish.creased_shapes`) and six procedural shapes (three CAD-like, three organic;
:func:`hypermd.publish.procedural_shapes`, at most 15000 faces) of generator seed :data:`SEED`, which no zoo run
trains on, each with its nearly flat edges flipped at random (:func:`hypermd.data.synthetic.irregular.flipped`,
share 0.5: spread about 0.3, a quarter of the vertices at valence 6), x :data:`hypermd.tune.TUNING_NOISE`: 48
cases. ``--connectivity`` (:data:`CONNECTIVITY`): ``flipped`` (the default), ``regular`` (the same shapes unflipped: a
training change that helps the irregular shapes should not cost the regular ones) or ``graded`` (refined towards
three random centres to :data:`GRADING` of their edge length, then flipped: face areas spanning about 0.3-3 of the
median, as sharp_sphere's 0.26-5.1 and julius's 0.24-2.6; flips alone keep them within 0.6-1.1).

* ``models``: each zoo model at its stored schedule (:func:`hypermd.tune.measure_schedule`: the schedule and its
  network alone), the record written after each model; a model already in it with the same file and schedule is
  skipped.
* ``filters``: every classical filter's oracle E_a per case (``heldout_filters.run_filters``: each filter's whole
  grid, best by the clean mesh; an oracle no user has).
* ``table``: per noise setting and overall each model's mean against the best filter per case (how many cases each
  model is ahead), and each model against ``--reference`` case by case (mean difference, its standard error, on
  how many cases the model is lower).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from heldout_filters import FILTERS, compare, row_cases, run_filters, schedule_row  # noqa: E402

from hypermd import zoo  # noqa: E402
from hypermd.atomic import atomic_write  # noqa: E402
from hypermd.data.synthetic.irregular import flipped  # noqa: E402
from hypermd.inference import Schedule  # noqa: E402
from hypermd.publish import creased_shapes, procedural_shapes  # noqa: E402
from hypermd.tune import TUNING_NOISE, measure_schedule  # noqa: E402

#: The generator seed of the shapes (hypermd.publish.UNSEEN_SEED: no zoo run draws its shapes from it).
SEED = 1
#: Curved-and-creased shapes and procedural shapes of that seed.
COUNT = 6
CONNECTIVITY = ("flipped", "regular", "graded")
#: ``graded``: the finest local edge length as a share of the shape's own (:func:`hypermd.data.synthetic.irregular.grade`).
GRADING = 0.35


def shapes(connectivity: str = "flipped") -> list[tuple[str, np.ndarray, np.ndarray]]:
    """The benchmark's clean meshes in one of :data:`CONNECTIVITY`."""
    if connectivity not in CONNECTIVITY:
        raise ValueError(f"connectivity must be one of {CONNECTIVITY}, got {connectivity!r}")
    meshes = [*creased_shapes(SEED, COUNT), *procedural_shapes(SEED, COUNT, 15000)]
    if connectivity == "regular":
        return meshes
    return flipped(meshes, SEED, grading=GRADING if connectivity == "graded" else 0.0)


def run_models(names: Sequence[str], out: Path, connectivity: str) -> dict[str, Any]:
    record: dict[str, Any] = json.loads(out.read_text()) if out.exists() else {"connectivity": connectivity, "models": {}}
    if record["connectivity"] != connectivity:
        raise SystemExit(f"{out}: recorded with {record['connectivity']} shapes, not {connectivity}")
    meshes, entries = None, zoo.entries()
    for name in names:
        net = zoo.load(name)
        schedule = Schedule.from_mapping(net.denoise_defaults).asdict()  # the file's defaults, the entry's on top
        done = record["models"].get(name, {})
        if done.get("sha256") == entries[name].sha256 and done.get("schedule") == schedule:
            continue  # measured already; a retuned schedule or a new file is measured again
        meshes = meshes or shapes(connectivity)
        search = measure_schedule(net, meshes, schedule, progress=True)
        record["models"][name] = {"sha256": entries[name].sha256, "schedule": schedule, **search}
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write(out, json.dumps(record, indent=1) + "\n")
        row = schedule_row(search, schedule)
        print(f"{name}: mean E_a {row['mean_E_a']:.3f} at its schedule", flush=True)
    return record


def model_cases(record: Mapping[str, Any], name: str) -> dict[tuple[str, str, float], float]:
    """A recorded model's E_a per case at its schedule."""
    if name not in record["models"]:
        raise SystemExit(f"no model {name!r} in the record (it has {sorted(record['models'])})")
    run = record["models"][name]
    row = schedule_row(run, run["schedule"])
    return row_cases(run, row, f"the record of {name}")


def table(record: Mapping[str, Any], filters: Mapping[str, Any], reference: str | None) -> str:
    names = list(record["models"])
    results = {name: compare(model_cases(record, name), filters) for name in names}
    groups = list(results[names[0]]["groups"])
    groups = [g for g in groups if g.startswith("noise ") or g.startswith("shape ") or g == "all"]
    kind = {"flipped": "flipped (irregular)", "graded": "graded and flipped"}.get(record["connectivity"], record["connectivity"])
    wide = max(20, *(len(n) for n in names))
    lines = [f"held-out shapes of seed {SEED}, {kind} connectivity: E_a in degrees, each model at its stored schedule "
             "(in brackets: on how many cases it is ahead of the best oracle filter)",
             "", f"{'group':<22} {'cases':>5} {'best filter':>11}" + "".join(f"  {n:>{wide}}" for n in names)]
    for g in groups:
        first = results[names[0]]["groups"][g]
        cells = "".join(f"  {results[n]['groups'][g]['model']:>{wide - 10}.3f} ({results[n]['groups'][g]['ahead']:>2} of {first['cases']:>2})"
                        for n in names)
        lines.append(f"{g:<22} {first['cases']:>5} {first['best_filter']:>11.3f}{cells}")
    if reference is not None:
        base = model_cases(record, reference)
        lines += ["", f"against {reference}, case by case (negative: lower E_a than it)", ""]
        for name in names:
            if name == reference:
                continue
            own = model_cases(record, name)
            diff = np.array([own[k] - base[k] for k in base])
            lines.append(f"  {name:<44} {diff.mean():+.3f} ± {diff.std(ddof=1) / np.sqrt(len(diff)):.3f}, "
                         f"lower on {int((diff < 0).sum())} of {len(diff)}")
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("what", choices=("models", "filters", "table"))
    parser.add_argument("files", nargs="+", type=Path, help="models/filters: OUT.json; table: MODELS.json [...] FILTERS.json")
    parser.add_argument("--models", nargs="+", default=[], metavar="NAME", help="models: zoo models to run")
    parser.add_argument("--connectivity", choices=CONNECTIVITY, default="flipped", help="the shapes flipped, as generated, or graded and flipped")
    parser.add_argument("--reference", default=None, help="table: the model the others are compared with case by case")
    args = parser.parse_args(argv)
    if args.what == "models":
        if not args.models:
            raise SystemExit("models needs --models NAME [NAME ...]")
        run_models(args.models, args.files[0], args.connectivity)
    elif args.what == "filters":
        run_filters(shapes(args.connectivity), TUNING_NOISE, FILTERS, args.files[0])
    else:
        if len(args.files) < 2:
            raise SystemExit("table needs MODELS.json [MODELS.json ...] FILTERS.json")
        records = [json.loads(p.read_text()) for p in args.files[:-1]]
        if len({r["connectivity"] for r in records}) > 1:
            raise SystemExit(f"table: the model records mix connectivities ({sorted({r['connectivity'] for r in records})})")
        record = {"connectivity": records[0]["connectivity"], "models": {k: v for r in records for k, v in r["models"].items()}}
        print(table(record, json.loads(args.files[-1].read_text()), args.reference))


if __name__ == "__main__":
    main()
