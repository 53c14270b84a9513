"""Can the guided refinement's strength follow the input? Rules from input measures, checked leave-one-mesh-out.

Run: ``python benchmarks/refine_adaptive.py [--model hyper_md.wide_mid_long_cascade] [--iterations 2]
[--cache /tmp/refine_cache] [--meshes NAME ...] [--fresh N] [--multipliers 1] [--out runs/refine_adaptive/NAME.json]``;
``--analyse FILE [FILE ...]`` reads saved runs (their cases together).

The held-out *training* meshes of the model's split (never the test set) get
a denser noise grid than schedule tuning's (:data:`NOISE`: Gaussian 0.1-0.7,
impulsive 0.1-0.5). The network runs once per case (cached as in
``refine_heldout.py``); then, with the model's own refinement settings, every
strength multiplier ``m`` of :data:`MULTIPLIERS` (the per-facet strength
becomes ``m x flat share``) is run for up to 16 steps, and each case records
its E_a after each step plus measures computable without ground truth
(:func:`measures`). The analysis fits rules "below a threshold of one measure
run A (multiplier, steps), else B", chooses each rule on all meshes but one
and measures it on the one left out.

The committed record (``runs/refine_adaptive/hyper_md.wide_mid_long_cascade.json``)
is of ``--meshes cad dragon mechanical2 organic_blob_000007_s0
cad_flange_000012_s0`` (nefertiti, 100k faces, left out for time): about
45 minutes on one thread. Its result is the ``refine_light_ratio`` gate
(:func:`hypermd.inference.noise_ratio` gives the numbers).

The wider check (``runs/refine_adaptive/hyper_md.wide_mid_long2_cascade.json``
and ``.nefertiti.json``, analysed together): ``--model
hyper_md.wide_mid_long2_cascade --multipliers 1 --fresh 8`` on the same five
meshes plus 8 procedural shapes of generator seed 1 (the zoo trained on seed
0's; 4 CAD, 4 organic, at most 15k faces), and ``--meshes nefertiti`` in a
second process: 14 meshes, 112 cases, about 35 minutes on two cores. Leave one
mesh out: one fixed setting (12 steps) 3.689, the noise ratio (threshold 2.78, 1 light
step when fitted on all) 3.573, the crease ratio alone 3.587, the two
thresholds of :class:`SmoothRule` 3.590; the per-case oracle 3.493.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from refine_heldout import is_cad, network_outputs  # noqa: E402

from hypermd import zoo  # noqa: E402
from hypermd.baselines.guided_normal import GuidedFiltering  # noqa: E402
from hypermd.baselines.neighbourhood import rows_of  # noqa: E402
from hypermd.geometry import face_normals, normal_angles  # noqa: E402
from hypermd.inference import Schedule  # noqa: E402
from hypermd.inference.denoisers import flat_share, noise_ratio  # noqa: E402
from hypermd.metrics import angular_error  # noqa: E402
from hypermd.publish import procedural_shapes  # noqa: E402

NOISE = (
    ("gaussian", 0.1), ("gaussian", 0.2), ("gaussian", 0.3), ("gaussian", 0.5), ("gaussian", 0.7),
    ("impulsive", 0.1), ("impulsive", 0.3), ("impulsive", 0.5),
)
MULTIPLIERS = (0.5, 1.0)
STEPS = 16


def measures(noisy: np.ndarray, vertices: np.ndarray, faces: np.ndarray, guidance: np.ndarray, patches) -> dict[str, float]:
    """Input measures without ground truth: how far the network moved the normals, and how curved its guidance is."""
    rows = rows_of(patches)
    other = rows != patches.indices
    bend = normal_angles(guidance[rows[other]], guidance[patches.indices[other]])
    moved = normal_angles(face_normals(noisy, faces), guidance)
    left = normal_angles(face_normals(vertices, faces), guidance)
    return {
        "moved_median": float(np.median(moved)),
        "moved_mean": float(np.mean(moved)),
        "left_median": float(np.median(left)),
        "bend_median": float(np.median(bend)),
        "bend_mean": float(np.mean(bend)),
        "flat_share": float(np.mean(flat_share(guidance, patches, 5.0))),
        "moved_over_bend": noise_ratio(face_normals(noisy, faces), guidance, patches),  # the shipped gate's measure
    }


def collect(
    model: str, iterations: int, cache: Path, only: list[str] | None = None, extra=(), multipliers=MULTIPLIERS
) -> list[dict]:
    schedule = Schedule.from_mapping(zoo.resolve(model).defaults, iterations=iterations)
    rows = []
    for case in network_outputs(model, iterations, cache, only, NOISE, extra):
        vertices, guidance, faces = case["vertices"], case["guidance"], case["faces"]
        refiner = GuidedFiltering(faces, len(vertices), radius=schedule.refine_radius)
        share = flat_share(guidance, refiner.patches, schedule.refine_flat_angle) if schedule.refine_flat_angle else np.ones(len(faces))
        errors = {}
        for m in multipliers:
            work, curve = vertices, [angular_error(vertices, faces, case["clean"])]
            for _ in range(STEPS):
                work = refiner(work, lambda n, v: guidance, schedule.refine_sigma_r, 1, schedule.refine_vertex_iterations, m * share)
                curve.append(angular_error(work, faces, case["clean"]))
            errors[f"{m:g}"] = curve
        row = {"mesh": case["mesh"], "kind": case["kind"], "level": case["level"], "faces": len(faces),
               "noisy_E_a": angular_error(case["noisy"], faces, case["clean"]), "errors": errors,
               **measures(case["noisy"], vertices, faces, guidance, refiner.patches)}
        rows.append(row)
        print(f"{case['mesh']} {case['kind']} {case['level']:g}: none {errors['1'][0]:.3f} full {errors['1'][-1]:.3f} "
              f"moved {row['moved_median']:.2f} bend {row['bend_median']:.2f} flat {row['flat_share']:.2f}", flush=True)
    return rows


@dataclasses.dataclass(frozen=True)
class Rule:
    """Below ``threshold`` of ``measure``: ``low`` (multiplier, steps); at or above: ``high``."""

    measure: str
    threshold: float
    low: tuple[str, int]
    high: tuple[str, int]

    def choice(self, row: dict) -> tuple[str, int]:
        return self.low if row[self.measure] < self.threshold else self.high

    def error(self, row: dict) -> float:
        m, k = self.choice(row)
        return row["errors"][m][k]


def options(rows: list[dict]) -> list[tuple[str, int]]:
    return [(m, k) for m in rows[0]["errors"] for k in (0, 1, 2, 4, 8, 12, 16)]


def mesh_mean(rows: list[dict], value) -> float:
    """Mean over meshes of each mesh's mean over its cases (every mesh weighs the same)."""
    names = sorted({r["mesh"] for r in rows})
    return float(np.mean([np.mean([value(r) for r in rows if r["mesh"] == n]) for n in names]))


def best_rule(rows: list[dict], measure: str | None) -> Rule:
    opts = options(rows)
    if measure is None:  # one setting for all: the fixed schedule
        m, k = min(opts, key=lambda o: mesh_mean(rows, lambda r: r["errors"][o[0]][o[1]]))
        return Rule("faces", np.inf, (m, k), (m, k))
    values = sorted({r[measure] for r in rows})
    cuts = [(a + b) / 2 for a, b in zip(values, values[1:])]
    best, best_err = None, np.inf
    for cut, low, high in itertools.product(cuts, opts, opts):
        rule = Rule(measure, cut, low, high)
        err = mesh_mean(rows, rule.error)
        if err < best_err - 1e-12:
            best, best_err = rule, err
    return best


@dataclasses.dataclass(frozen=True)
class SmoothRule:
    """A two-threshold gate, tried and not shipped: ``light`` steps below noise ratio ``smooth`` where the crease ratio
    (mean over median 1-ring bend of the prediction) is under ``crease``, below ``creased`` elsewhere; else ``full``
    steps (multiplier 1). On the 14-mesh record it fits better (3.523) but holds out no better than the noise ratio
    alone (3.590 against 3.573): the smooth meshes disagree (the knot and one blob want no steps at any noise,
    nefertiti wants 16 from Gaussian 0.2 on), and the folds' crease cuts range from 1.15 to 2.71."""

    crease: float
    smooth: float
    creased: float
    light: int
    full: int = STEPS

    def error(self, row: dict) -> float:
        threshold = self.smooth if row["crease"] < self.crease else self.creased
        return row["errors"]["1"][self.light if row["moved_over_bend"] < threshold else self.full]


def _middle(values: np.ndarray, errors: np.ndarray, tolerance: float = 1e-9) -> int:
    """Index of the middle one of the values whose error ties the least (a threshold in the middle of its plateau)."""
    tied = np.flatnonzero(errors <= errors.min() + tolerance)
    return int(tied[len(tied) // 2])


def best_smooth_rule(rows: list[dict]) -> SmoothRule:
    """The :class:`SmoothRule` of least mean E_a over ``rows``' meshes.

    The error splits into the smooth rows' part (depends on ``smooth`` only)
    and the creased rows' (``creased`` only), so each crease cut and light
    count takes the best of each part. Of thresholds that tie, the middle one
    of the plateau is taken (crease cuts lie between the rows' values).
    """
    names = sorted({r["mesh"] for r in rows})
    weight = np.array([1.0 / (len(names) * sum(q["mesh"] == r["mesh"] for q in rows)) for r in rows])
    ratio = np.array([r["moved_over_bend"] for r in rows])
    crease = np.array([r["crease"] for r in rows])
    full = np.array([r["errors"]["1"][STEPS] for r in rows])
    values = np.unique(crease)
    cuts = (values[1:] + values[:-1]) / 2
    ratios = np.array([0.0, *np.arange(1.0, 16.01, 0.25)])
    creased_ratios = np.array([0.0, 2.0, 2.5, 2.75, 3.0, 3.5, 4.0])
    per_cut = []  # (error, smooth, creased, light): the best of each crease cut
    for c, cut in enumerate(cuts):
        smooth_rows = crease < cut
        options = []
        for light in (1, 2, 3, 4):
            low = np.array([r["errors"]["1"][light] for r in rows])

            def part(thresholds: np.ndarray, mask: np.ndarray) -> np.ndarray:
                chosen = np.where(ratio[None, :] < thresholds[:, None], low[None, :], full[None, :])
                return (chosen * (weight * mask)[None, :]).sum(axis=1)

            smooth_err, creased_err = part(ratios, smooth_rows), part(creased_ratios, ~smooth_rows)
            i, j = _middle(ratios, smooth_err), _middle(creased_ratios, creased_err)
            options.append((smooth_err[i] + creased_err[j], ratios[i], creased_ratios[j], light))
        per_cut.append(min(options, key=lambda o: o[0]))
    c = _middle(cuts, np.array([o[0] for o in per_cut]))
    _, smooth, creased, light = per_cut[c]
    return SmoothRule(float(cuts[c]), float(smooth), float(creased), int(light))


def with_crease(rows: list[dict]) -> list[dict]:
    """Each row with its crease ratio, the mean over the median 1-ring bend (CAD parts 2.1-11.6, smooth surfaces 1.0-2.2)."""
    return [{**r, "crease": r["bend_mean"] / max(r["bend_median"], 1e-12)} for r in rows]


def analyse(rows: list[dict]) -> None:
    names = sorted({r["mesh"] for r in rows})
    print(f"{len(rows)} cases on {len(names)} held-out meshes: {', '.join(names)}")
    print(f"\n{'case':34s} {'none':>6s} {'x1 16':>6s} {'best':>6s} (mult, steps)  moved  bend  flat  moved/bend crease")
    for r in rows:
        o = min(options(rows), key=lambda o: r["errors"][o[0]][o[1]])
        print(f"{r['mesh'][:16]:16s} {r['kind'][:4]} {r['level']:<4g}       {r['errors']['1'][0]:6.2f} {r['errors']['1'][16]:6.2f} "
              f"{r['errors'][o[0]][o[1]]:6.2f} ({o[0]:>4s}, {o[1]:2d})  {r['moved_median']:5.2f} {r['bend_median']:5.2f} "
              f"{r['flat_share']:5.2f} {r['moved_over_bend']:6.2f} {r.get('crease', np.nan):6.2f}")
    if len(names) < 2:
        print("\n(rules need two meshes or more: analyse this record together with another, --analyse A B)")
        return
    oracle = mesh_mean(rows, lambda r: min(r["errors"][m][k] for m, k in options(rows)))
    print(f"\nper-case oracle (not a rule): {oracle:.3f}")
    print(f"{'rule on':18s} {'all (fit)':>11s} {'leave one mesh out':>19s}  CAD / organic (LOMO)   fitted on all")
    for measure in (None, "moved_median", "moved_mean", "left_median", "bend_median", "flat_share", "moved_over_bend", "crease"):
        fit = best_rule(rows, measure)
        held = {}
        for n in names:
            rule = best_rule([r for r in rows if r["mesh"] != n], measure)
            held[n] = np.mean([rule.error(r) for r in rows if r["mesh"] == n])
        cad = np.mean([v for n, v in held.items() if is_cad(n)])
        organic = np.mean([v for n, v in held.items() if not is_cad(n)])
        print(f"{measure or 'fixed':18s} {mesh_mean(rows, fit.error):11.3f} {np.mean(list(held.values())):19.3f}  {cad:6.3f} / {organic:6.3f}   {fit}")
    if "1" not in rows[0]["errors"]:
        return
    fit = best_smooth_rule(rows)
    held = {}
    print("\nthe two-threshold gate (crease ratio picks the noise-ratio threshold), leave one mesh out:")
    for n in names:
        rule = best_smooth_rule([r for r in rows if r["mesh"] != n])
        held[n] = np.mean([rule.error(r) for r in rows if r["mesh"] == n])
        print(f"  without {n:28s} {held[n]:7.3f}  {rule}")
    cad = np.mean([v for n, v in held.items() if is_cad(n)])
    organic = np.mean([v for n, v in held.items() if not is_cad(n)])
    print(f"{'crease + ratio':18s} {mesh_mean(rows, fit.error):11.3f} {np.mean(list(held.values())):19.3f}  {cad:6.3f} / {organic:6.3f}   {fit}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="hyper_md.wide_mid_long_cascade")
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--cache", type=Path, default=Path("/tmp/refine_cache"))
    parser.add_argument("--out", type=Path)
    parser.add_argument("--meshes", nargs="+", help="only these held-out meshes")
    parser.add_argument("--analyse", type=Path, nargs="+", help="analyse saved runs (their cases together) instead of collecting")
    parser.add_argument("--fresh", type=int, default=0, metavar="N",
                        help="also N procedural shapes of generator seed --fresh-seed (CAD and organic in turn)")
    parser.add_argument("--fresh-seed", type=int, default=1, help="a generator seed the model's data did not use")
    parser.add_argument("--fresh-max-faces", type=int, default=15000)
    parser.add_argument("--multipliers", type=float, nargs="+", default=list(MULTIPLIERS))
    args = parser.parse_args()
    if args.analyse:
        analyse(with_crease([row for path in args.analyse for row in json.loads(path.read_text())]))
        return
    torch.set_num_threads(1)
    extra = procedural_shapes(args.fresh_seed, args.fresh, args.fresh_max_faces) if args.fresh else []
    rows = collect(args.model, args.iterations, args.cache, args.meshes, extra, tuple(args.multipliers))
    out = args.out or Path("runs/refine_adaptive") / f"{args.model}.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(rows, indent=1))
    analyse(with_crease(rows))


if __name__ == "__main__":
    main()
