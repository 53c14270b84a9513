#!/usr/bin/env bash
# Issue #13's one prepared GPU check, for a session that is lent a device machine (the `device` tool: one call,
# 15 minutes of device time in all). From the repository root:
#
#   bash benchmarks/device_check.sh pack      here: makes .device/ (ignored): the wheels the GPU image lacks
#                                             (trimesh, hydra-core, omegaconf, antlr4) and a zoo of the default
#                                             model alone (a routed default: its high side, made the default
#                                             there); then takes zoo/*.pt and runs/ out of git's index (not
#                                             off the disk) so that the working tree that travels is under the
#                                             tool's 64 MiB (the tracked zoo alone is about 200 MB)
#   run(command="bash benchmarks/device_check.sh", carry=[".device"], timeout_s=590)
#                                             there: the steps below, each under its own time limit, results
#                                             in $OUT (7 files)
#   bash benchmarks/device_check.sh restore   here, at once after the run: puts the index back as it was
#                                             (pack refuses to start on staged changes, so nothing else is lost)
#
# Steps on the device (logs in $OUT; a step that fails or runs out of time is noted in steps.txt and the next
# one still runs):
#   env.txt                 nvidia-smi, torch and CUDA versions, CPU cores
#   bench_network_mid.txt   benchmarks/bench_network.py --device cuda at the zoo's `mid` widths: inference and
#                           stage-1 training patches/s at several batch sizes (the batch size is chosen from it),
#                           counted FLOP, the GPU's fp32 matmul GFLOP/s, the CUDA profile
#   bench_network_paper.txt the same at GCN-Denoiser's `paper` widths
#   bench_denoise.txt       benchmarks/bench_denoise.py --device cuda: the default model at two batch sizes on the
#                           three mesh sizes (generated stand-ins for twelve and lucy: ../shared does not travel)
#                           beside BNF and GNF on that machine's CPU
#   fit_paper.log           one short stage-1 epoch of gcn_denoiser at the `paper` widths through trainer=gpu
#                           (Lightning, 16-mixed) on the procedural data: the GPU training path end to end
#   fit_paper.tar.gz        its summary.json, model.pt and TensorBoard log
#   steps.txt               each step's exit status and seconds
#
# SMOKE=1 bash benchmarks/device_check.sh runs every step here on the CPU at toy sizes (OUT defaults to
# runs/device_check), to check the script before a device call spends time on it.
set -uo pipefail

pack() {
  set -e
  if ! git diff --cached --quiet; then
    echo "device_check pack: git's index has staged changes; commit or unstage them first (restore resets the index)" >&2
    exit 1
  fi
  local exclude=.git/info/exclude
  mkdir -p .git/info .device/whl .device/zoo
  touch "$exclude"
  [ ! -s "$exclude" ] || [ -z "$(tail -c 1 "$exclude")" ] || echo >> "$exclude"  # end its last line first
  for pattern in '/.device/' '/zoo/*.pt'; do
    grep -qxF "$pattern" "$exclude" || echo "$pattern" >> "$exclude"
  done
  local versions
  versions=$(python -c "from importlib.metadata import version as v; print(*(f'{p}=={v(p)}' for p in ('trimesh', 'hydra-core', 'omegaconf')))")
  # shellcheck disable=SC2086  # several NAME==VERSION words
  python -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 --implementation cp \
    --platform manylinux2014_x86_64 -d .device/whl $versions
  # antlr4 4.9.3 (what omegaconf 2.3 needs) is published as a source archive only: built into a wheel here
  python -m pip wheel -q --no-deps -w .device/whl "antlr4-python3-runtime==$(python -c "from importlib.metadata import version; print(version('antlr4-python3-runtime'))")"
  python - <<'EOF'
import json
import shutil
from hypermd import zoo

name = zoo.default_name()
entry = zoo.entries()[name]
rows = json.loads((zoo.ZOO_DIR / "index.json").read_text())
if entry.route:  # a routed default's two sides are four model files; the device times one network: its high side
    known = zoo.entries()
    spec = zoo.check_route(entry.route, known, name)
    name, entry = spec.high, known[spec.high]
    # at the schedule the route runs it at (the route's own for the side, where it sets one)
    rows = [{**row, "default": row["name"] == name, **({"denoise": spec.side_defaults("high", known)} if row["name"] == name else {})} for row in rows]
    print(f"device_check pack: the default routes by noise; its high side {name} is the device's default")
open(".device/zoo/index.json", "w").write(json.dumps(rows, indent=1))
for file in filter(None, (entry.file, entry.second_file)):
    shutil.copy(zoo.ZOO_DIR / file, f".device/zoo/{file}")
print(f"device_check pack: .device/zoo holds {name} ({entry.file}{', ' + entry.second_file if entry.second_file else ''})")
EOF
  git rm -r -q --cached --ignore-unmatch -- 'zoo/*.pt' runs
  local tracked carried
  tracked=$(git ls-files -z | xargs -0 du -cb 2>/dev/null | tail -1 | cut -f1)
  carried=$(du -sb .device | cut -f1)
  echo "device_check pack: tracked files $((tracked / 1048576)) MiB + .device $((carried / 1048576)) MiB travel (limit 64 MiB)"
  echo "now: run(command=\"bash benchmarks/device_check.sh\", carry=[\".device\"], timeout_s=590); then at once: bash benchmarks/device_check.sh restore"
}

restore() {
  git reset -q -- zoo runs
  if [ -f .git/info/exclude ]; then
    grep -vxF '/zoo/*.pt' .git/info/exclude > .git/info/exclude.new || true
    mv .git/info/exclude.new .git/info/exclude
  fi
  echo "device_check restore: the index holds zoo/*.pt and runs/ again ($(git ls-files -- 'zoo/*.pt' | wc -l) model files)"
}

# One step: `step NAME SECONDS COMMAND...`, its output in $out/NAME, its status and time in $out/steps.txt.
step() {
  local name=$1 limit=$2 start rc
  shift 2
  start=$(date +%s)
  timeout "$limit" "$@" > "$out/$name" 2>&1
  rc=$?
  echo "$name rc=$rc seconds=$(($(date +%s) - start))$([ $rc = 124 ] && echo " (stopped at its ${limit} s limit)")" | tee -a "$out/steps.txt"
}

check() {
  out=${OUT:-runs/device_check}
  mkdir -p "$out"
  : > "$out/steps.txt"
  export PYTHONUNBUFFERED=1 PYTHONPATH=$PWD${PYTHONPATH:+:$PYTHONPATH}
  if [ -d .device/whl ] && [ -z "${SMOKE:-}" ]; then
    python3 -m pip install -q --no-index --no-deps --no-compile --no-cache-dir --upgrade --target /tmp/site .device/whl/*.whl \
      && export PYTHONPATH=$PYTHONPATH:/tmp/site
  fi
  [ -f .device/zoo/index.json ] && export HYPERMD_ZOO=$PWD/.device/zoo
  local cache fit_dir
  cache=$(mktemp -d)
  fit_dir=$cache/fit_paper
  export HYPERMD_CACHE=$cache
  if [ -n "${SMOKE:-}" ]; then
    local dev=cpu net_args=(--patches 128 --train-patches 128 --infer-batch 64 128 --train-batch 64 --repeats 1 --profile-rows 5)
    local paper_args=(--patches 32 --train-patches 32 --infer-batch 32 --train-batch 32 --repeats 1 --no-profile)
    local denoise_args=(--meshes small --repeats 1 --batch-sizes 256 --no-baselines)
    local fit_args=(model.kwargs.preset=cpu trainer=smoke data.source.n_shapes=2 data.source.max_faces=7000)
  else
    local dev=cuda net_args=(--patches 16384 --train-patches 16384 --infer-batch 1024 4096 16384 --train-batch 256 1024 4096 --repeats 5)
    local paper_args=(--patches 8192 --train-patches 8192 --infer-batch 1024 4096 8192 --train-batch 256 1024 --repeats 3)
    local denoise_args=(--repeats 2 --batch-sizes 4096 16384)
    local fit_args=(model.kwargs.preset=paper stages=paper trainer=gpu data.build_workers=12 data.samples_per_epoch=65536)
  fi
  step env.txt 60 bash -c "nvidia-smi || true; python -c 'import torch; print(\"torch\", torch.__version__, \"cuda\", torch.version.cuda, \"available\", torch.cuda.is_available(), torch.cuda.get_device_name() if torch.cuda.is_available() else \"\")'; nproc; free -g"
  step bench_network_mid.txt 150 python benchmarks/bench_network.py --device $dev --models hyper_md gcn_denoiser --preset mid "${net_args[@]}"
  step bench_network_paper.txt 100 python benchmarks/bench_network.py --device $dev --models gcn_denoiser hyper_md --preset paper "${paper_args[@]}"
  step bench_denoise.txt 150 python benchmarks/bench_denoise.py --device $dev "${denoise_args[@]}"
  step fit_paper.log 100 python -m hypermd.fit model=gcn_denoiser "${fit_args[@]}" stages.stage1.epochs=1 reuse_stage1=false \
    threads=4 run_dir="$fit_dir"
  tar -czf "$out/fit_paper.tar.gz" -C "$fit_dir" --exclude='*.ckpt' . 2>/dev/null || echo "fit_paper.tar.gz: no run folder" >> "$out/steps.txt"
  rm -rf "$cache"
}

case "${1:-check}" in
  pack) pack ;;
  restore) restore ;;
  check) check ;;
  *) echo "usage: bash benchmarks/device_check.sh [pack|check|restore]" >&2; exit 2 ;;
esac
