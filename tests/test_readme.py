"""The README's commands run as written from a fresh clone (long ones with the overrides the README documents).

:func:`readme_commands` takes every line of the README's ``bash`` blocks;
:func:`plan` says how each is run here: as written; with the README's
shortening overrides (``trainer=smoke`` for ``fit``; for ``evaluate`` the quick
``methods=[...] levels=[0.2] pictures=false``), added only where the command
does not set that key itself; only the part after ``&&`` of a
``pip install ... && CMD`` line (the installation is what ``.ci/run`` does);
or not at all, with the reason (a GPU, a SLURM cluster, this project's real
meshes, the test suite itself, the benchmarks). The slow test runs them in
README order in one empty folder, so later commands use the files earlier
ones wrote (``noisy.obj``, ``runs/hyper_md/model.pt``, ...). With
``HYPERMD_README_TIMES=FILE`` it appends each command's wall time there as
JSON lines.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: Added to a command of that module when it does not set the key (the README documents them).
SHORTEN = {
    "hypermd.fit": ["trainer=smoke"],
    "hypermd.evaluate": ["methods=[noisy,gnf,hyper_md.shared_cpu]", "levels=[0.2]", "pictures=false"],
}


def readme_commands(text: str | None = None) -> list[tuple[int, str]]:
    """(line number, command) of every line of the README's ``bash`` blocks (continuations joined, comments dropped)."""
    text = README.read_text() if text is None else text
    commands: list[tuple[int, str]] = []
    inside, pending, start = False, "", 0
    for number, line in enumerate(text.splitlines(), start=1):
        if line.strip().startswith("```"):
            inside = line.strip() == "```bash" and not inside
            continue
        if not inside:
            continue
        code = re.sub(r"(^|\s)#\s.*$", "", line).rstrip()  # a comment: '#' then a space, after a space
        if not code.strip():
            continue
        if not pending:
            start = number
        if code.endswith("\\"):
            pending += code[:-1].strip() + " "
            continue
        code = code.strip()
        commands.append((start, (pending + code).strip()))
        pending = ""
    return commands


def _sets(command: str, key: str) -> bool:
    return re.search(rf"(^|\s)\+?{re.escape(key)}=", command) is not None


def plan(command: str) -> tuple[str | None, str]:
    """(reason it is not run here or None, the command to run)."""
    if command.startswith("pip install"):
        if " && " not in command:
            return "an installation (.ci/run does it)", command
        command = command.split(" && ", 1)[1]
    if command.startswith("python -m pytest"):
        return "the test suite itself (.ci/run runs it)", command
    if command.startswith("python benchmarks/"):
        return "a benchmark (minutes each; it reports its own timings)", command
    if any(word in command for word in ("data=shared", "data=mixed", "experiment=zoo_", "experiment=learning_curve", "../shared/meshes")):
        # not in a user's clone; here its first run builds a cache of 14 real meshes (many minutes)
        return "reads this project's real meshes (../shared/meshes, not in a clone)", command
    if "hydra/launcher=slurm" in command:
        if shutil.which("sbatch") is None:
            return "submits to a SLURM cluster (the preset is tested by composing it)", command
    if any(word in command for word in ("trainer=gpu", "trainer=ddp", "--device cuda")):
        if not torch.cuda.is_available():
            return "needs a CUDA GPU (the DDP preset is tested on CPU processes)", command
    match = re.match(r"python -m (hypermd\.\w+)", command)
    if match and match.group(1) in SHORTEN:
        extra = [o for o in SHORTEN[match.group(1)] if not _sets(command, o.split("=", 1)[0])]
        command = " ".join([command, *extra])
    return None, command


def test_readme_commands_are_found_and_each_has_a_plan():
    commands = readme_commands()
    assert len(commands) > 30
    texts = [c for _, c in commands]
    assert "python -m hypermd.sample box -o noisy.obj --clean clean.obj --gaussian 0.3" in texts
    assert any(c.startswith("python -m hypermd.denoise scans/ --output-dir") for c in texts)
    for number, command in commands:
        reason, runnable = plan(command)
        if reason is None:
            assert "../shared" not in runnable, (number, command)
            module = re.match(r"python -m (hypermd\.\w+)", runnable)
            if module:
                assert (ROOT / (module.group(1).replace(".", "/") + ".py")).is_file(), (number, command)
    # the shortening is documented where the commands are
    text = README.read_text()
    assert "trainer=smoke" in text and "methods=[noisy,gnf,hyper_md.shared_cpu] levels=[0.2] pictures=false" in text


def test_plan_shortens_only_keys_the_command_leaves_open():
    assert plan("python -m hypermd.fit model=hyper_md")[1] == "python -m hypermd.fit model=hyper_md trainer=smoke"
    reason, cmd = plan("python -m hypermd.evaluate meshes_root=d methods=[noisy]")
    assert reason is None and cmd.count("methods=") == 1 and "levels=[0.2]" in cmd
    assert plan("pip install torch==2.13.0 -e . && python -m hypermd.fit model=hyper_md")[1].endswith("trainer=smoke")
    assert plan("pip install torch==2.13.0 -e \".[dev]\" && python -m pytest")[0] is not None
    assert readme_commands("```bash\npython -m a x=1 \\\n  y=2   # note\n# only a comment\n```\n```python\nno\n```") == [(2, "python -m a x=1 y=2")]


@pytest.mark.slow
def test_readme_commands_run_in_order_from_an_empty_folder(tmp_path):
    times_file = os.environ.get("HYPERMD_README_TIMES")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "HYPERMD_CACHE": str(tmp_path / "cache"), "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1")}
    env.pop("HYPERMD_ZOO", None)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env['PATH']}"  # `python` is this interpreter
    work = tmp_path / "clone"
    work.mkdir()
    for number, command in readme_commands():
        reason, runnable = plan(command)
        record = {"line": number, "command": command, "ran": runnable if reason is None else None, "skipped": reason}
        if reason is None:
            started = time.perf_counter()
            done = subprocess.run(["bash", "-e", "-c", runnable], cwd=work, env=env, capture_output=True, text=True, timeout=1800)
            record.update(seconds=round(time.perf_counter() - started, 1), rc=done.returncode)
            assert done.returncode == 0, f"README line {number}: {runnable}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
        if times_file:
            with open(times_file, "a") as fh:
                fh.write(json.dumps(record) + "\n")
