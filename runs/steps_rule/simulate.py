"""Would a cheaper stopping rule for oracle steps runs change any result? Replayed on the committed search records.

Run: python runs/steps_rule/simulate.py > runs/steps_rule/simulate.txt

Every ``*+search.json`` result of the full evaluation (runs/evaluate/wide: the test tables' exact searches, BNF and
GNF along their iteration axis, each case once) stores, per setting it ran, the E_a after every iteration up to where
:class:`hypermd.evaluation.oracle.StepWatch` stopped (``steps.trajectory``). The replay feeds that trajectory to a
StepWatch with another ``patience`` / ``share`` (and with or without the floor, the grid's largest count): a rule
that stops no later than the recorded one sees a prefix of the trajectory, so its best count follows from the record.
A rule under which no setting of any search gets another best count gives every search the same path and result
(the coordinate moves read only the scores), so its saving is exact; any setting that changes is listed. Today's
rule replayed is checked against each record (the records round E_a to 4 decimals: the settings where that
changes the replay are listed).
"""
import glob
import json
import math
from collections import defaultdict

from hypermd.baselines import create_baseline
from hypermd.evaluation.oracle import STEP_PATIENCE, STEP_SHARE, StepWatch

TODAY = (True, STEP_PATIENCE, STEP_SHARE)
RULES = [TODAY, (False, 10, 3.0), (True, 10, 2.0), (False, 10, 2.0), (False, 5, 3.0), (False, 5, 2.0), (True, 5, 2.0),
         (False, 10, 1.5), (False, 5, 1.0)]


def replay(trajectory, low, least, patience, share):
    """The StepWatch of one rule fed a recorded trajectory (None: a non-finite score), as far as it goes."""
    watch = StepWatch(lambda value: value, low, least, patience=patience, share=share)
    for step, value in enumerate(trajectory, start=1):
        if watch(step, math.inf if value is None else value):
            break
    return watch


files = sorted(glob.glob("runs/evaluate/wide/results/**/*+search.json", recursive=True))
totals: dict[tuple, int] = defaultdict(int)
changed: dict[tuple, list] = defaultdict(list)
per_method: dict[str, dict] = defaultdict(lambda: defaultdict(int))
recorded_total = settings = up_to = 0
rounding: list[tuple] = []
cost = []
for path in files:
    rec = json.load(open(path))
    name = rec["method"].split("+")[0]
    grid = create_baseline(name).grid()  # the registered grid (the test runs had no grids override)
    record_cost = 0
    for entry in rec["tuning"]:
        steps = entry.get("steps")
        if not steps:
            continue
        axis, low, traj = steps["axis"], int(steps["bounds"][0]), steps["trajectory"]
        least = max(s[axis] for s in grid)
        settings += 1
        recorded_total += steps["run"]
        record_cost += steps["run"]
        per_method[name]["recorded"] += steps["run"]
        ref = replay(traj, low, least, STEP_PATIENCE, STEP_SHARE)
        # The record keeps E_a to 4 decimals, so a fall near the 1e-4 tolerance may read otherwise in the replay:
        # counted, and every rule is compared with today's rule replayed on the same rounded values.
        recorded_step = entry["params"][axis] or 0
        if ref.step != recorded_step or (steps["stopped"] == "patience" and len(ref.trajectory) != steps["run"]):
            rounding.append((path.split("results/")[-1], entry["params"], recorded_step, ref.step, steps["run"], len(ref.trajectory)))
        up_to += ref.step
        for rule in RULES:
            floor, patience, share = rule
            got = replay(traj, low, least if floor else 0, patience, share)
            totals[rule] += len(got.trajectory)
            per_method[name][rule] += len(got.trajectory)
            if got.step != ref.step:
                changed[rule].append((path.split("results/")[-1], entry["params"], ref.step, ref.best, got.step, got.best))
    cost.append((record_cost, path.split("results/")[-1]))

print(f"{len(files)} search records, {settings} steps settings, {recorded_total} iterations recorded")
print("| floor | patience | share | iterations | of recorded | settings with another best count |")
print("|---|---:|---:|---:|---:|---:|")
for rule in RULES:
    print(f"| {'yes' if rule[0] else 'no'} | {rule[1]} | {rule[2]:g} | {totals[rule]} | {totals[rule] / recorded_total:.3f} | {len(changed[rule])} |")
for name, d in per_method.items():
    print(name, "recorded", d["recorded"], " ".join(f"{'F' if r[0] else 'n'}{r[1]}x{r[2]:g}:{d[r] / d['recorded']:.3f}" for r in RULES))
for rule in RULES:
    for c in changed[rule][:8]:
        print(rule, "%s %s: best count %s (%.4f) -> %s (%.4f)" % c)
print(f"today's rule replayed on the rounded trajectories: {len(rounding)} of {settings} settings differ from their record "
      "(best count or stop)" + "".join("\n  %s %s: best count %s, replayed %s; run %s, replayed %s" % r for r in rounding))
# Where the recorded iterations go: up to each setting's best count (needed by any rule) and after it (the patience).
print(f"iterations up to each setting's best count {up_to} ({up_to / recorded_total:.3f}), after it "
      f"{recorded_total - up_to} ({1 - up_to / recorded_total:.3f})")
cost.sort(reverse=True)
top = sum(c for c, _ in cost[:10])
print(f"the 10 dearest of {len(cost)} records hold {top / recorded_total:.3f} of the iterations:",
      ", ".join(f"{p} {c}" for c, p in cost[:10]))
