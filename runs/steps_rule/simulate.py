"""Would a cheaper stopping rule for oracle steps runs change any result? Simulated on the committed search records.

Run: python runs/steps_rule/simulate.py > runs/steps_rule/simulate.txt

Every ``*+search.json`` result under runs/evaluate/ (the test tables' exact searches: BNF, GNF along their iteration
axis) stores, per setting it ran, the E_a after every iteration up to where :class:`hypermd.evaluation.oracle.StepWatch`
stopped (``steps.trajectory``). A rule that stops no later than the recorded one sees a prefix of that trajectory,
so its best count and E_a for the setting follow from the record. A rule under which no setting of any search scores
differently gives every search the same path and result (the coordinate moves read only the scores), so its saving
is exact; any setting that scores differently is listed.

Rules: ``floor`` (run on at least to the grid's largest count, as now: yes / no) and the patience max(P, S x best
count) for P, S in a few values no larger than today's 10, 3.
"""
import glob
import math
from collections import defaultdict

import json

from hypermd.baselines import create_baseline

TOL = 1e-4


def watch(traj, low, least, patience, share):
    """(best step, best value, iterations run) of StepWatch's rule on a recorded trajectory, or None past its end."""
    best, step = math.inf, 0
    for t, value in enumerate(traj, start=1):
        if not math.isfinite(value):
            return step, best, t
        if t >= low and value < best - TOL:
            best, step = value, t
        if step > 0 and t >= least and t - step >= max(patience, math.ceil(share * step)):
            return step, best, t
    return None  # the record stopped first (a bound): the rule would have gone on


RULES = [(True, 10, 3.0), (False, 10, 3.0), (True, 10, 2.0), (False, 10, 2.0), (False, 5, 3.0), (False, 5, 2.0),
         (True, 5, 2.0), (False, 10, 1.5), (False, 5, 1.0)]
files = sorted(glob.glob("runs/evaluate/**/*+search.json", recursive=True))
totals = defaultdict(int)
changed = defaultdict(list)
recorded_total = 0
settings = 0
per_method = defaultdict(lambda: defaultdict(int))
for path in files:
    rec = json.load(open(path))
    name = rec["method"].split("+")[0]
    grid = create_baseline(name).grid()  # the registered grid (the test runs had no grids override)
    for entry in rec["tuning"]:
        steps = entry.get("steps")
        if not steps:
            continue
        axis = steps["axis"]
        low = int(steps["bounds"][0])
        least = max(s[axis] for s in grid)
        traj = steps["trajectory"]
        settings += 1
        recorded_total += steps["run"]
        per_method[name]["recorded"] += steps["run"]
        ref = watch(traj, low, least, 10, 3.0)
        for floor, patience, share in RULES:
            got = watch(traj, low, least if floor else 0, patience, share)
            key = (floor, patience, share)
            if got is None:  # ran to the record's end: same as recorded
                run, same = len(traj), True
                best_ok = True
            else:
                run = got[2]
                best_ok = ref is None and abs(got[1] - min(v for v in traj[low - 1:] if math.isfinite(v))) < TOL or \
                    ref is not None and got[0] == ref[0]
            if ref is None and got is not None:
                # the record hit its bound or broke: compare with the best the record holds
                finite = [(v, i + 1) for i, v in enumerate(traj) if math.isfinite(v) and i + 1 >= low]
                best_ok = abs(got[1] - min(finite)[0]) < TOL
            totals[key] += run
            per_method[name][key] += run
            if not best_ok:
                changed[key].append((path.split("results/")[-1], entry["params"], ref and ref[1], got[1], got[0], ref and ref[0]))
print(f"{len(files)} search records, {settings} steps settings, {recorded_total} iterations recorded")
print("| floor | patience | share | iterations | of recorded | settings scored differently |")
print("|---|---:|---:|---:|---:|---:|")
for key in RULES:
    print(f"| {'yes' if key[0] else 'no'} | {key[1]} | {key[2]:g} | {totals[key]} | {totals[key] / recorded_total:.3f} | {len(changed[key])} |")
for name, d in per_method.items():
    print(name, "recorded", d["recorded"], " ".join(f"{'F' if k[0] else 'n'}{k[1]}x{k[2]:g}:{d[k] / d['recorded']:.3f}" for k in RULES))
for key in RULES:
    for c in changed[key][:8]:
        print(key, c)

# Where the recorded iterations go: up to each setting's best count (needed by any rule) and after it (the patience).
up_to = after = 0
biggest = []
for path in files:
    rec = json.load(open(path))
    for entry in rec["tuning"]:
        steps = entry.get("steps")
        if not steps:
            continue
        traj = steps["trajectory"]
        finite = [(v, i + 1) for i, v in enumerate(traj) if math.isfinite(v) and i + 1 >= steps["bounds"][0]]
        best_step = min(finite)[1] if finite else 0
        up_to += best_step
        after += steps["run"] - best_step
    biggest.append((sum(e["steps"]["run"] for e in rec["tuning"] if e.get("steps")), path.split("results/")[-1]))
print(f"iterations up to each setting's best count {up_to} ({up_to / recorded_total:.3f}), after it {after} ({after / recorded_total:.3f})")
biggest.sort(reverse=True)
top = sum(b for b, _ in biggest[:10])
print(f"the 10 dearest of {len(biggest)} records hold {top / recorded_total:.3f} of the iterations:", ", ".join(f"{p} {b}" for b, p in biggest[:10]))
