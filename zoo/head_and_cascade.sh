# Sourced by the zoo scripts (zoo/train_zoo_wide_mid_copies2.sh, zoo/train_zoo_wide_mid_copies3.sh): the steps after
# a stage 1, from the repository root.
#   head_and_cascade TAG STAGE1_CKPT COPIES LOGDIR THREADS [cascade]
# hyper_md's stages 2 + 3 over every cached training patch of COPIES noisy copies per level, on the N_D of
# STAGE1_CKPT (THREADS torch threads), published as hyper_md.TAG; then its schedule search on the held-out training
# meshes on one core beside its cascade's fit on the other (the cascade's first pass, one network iteration without
# refinement, depends on neither), the cascade published as hyper_md.TAG_cascade with its grid retune at the first
# network's refinement settings (the test set only measures), and the training-time backfill. With `cascade` it
# starts at the search, for a machine that has the entry hyper_md.TAG but not its run folder. Logs in LOGDIR.
# HEAD_EXPERIMENT names the experiment config of both fits (default zoo_wide_mid; zoo_wide_large for that preset).
# HEAD_SETTINGS adds override words to both fits (e.g. data.nodes=64 data.ring=3: the stage 1's patch size).
head_and_cascade() {
  local tag=$1 stage1=$2 copies=$3 log=$4 threads=$5 from=${6:-}
  local test_dir=${HYPERMD_MESHES:-../shared/meshes}/test experiment=${HEAD_EXPERIMENT:-zoo_wide_mid} extra=${HEAD_SETTINGS:-}
  mkdir -p "$log"
  if [ "$from" != cascade ]; then
    # shellcheck disable=SC2086  # the extra settings are several override words
    python -m hypermd.fit experiment="$experiment" model=hyper_md data.noise.copies="$copies" 'stage=[2,3]' \
      init_from="$stage1" features.max_patches=null threads="$threads" $extra hydra.run.dir="$log/hyper_md" >> "$log/hyper_md.log" 2>&1
    python -m hypermd.publish "$log/hyper_md" --tag "$tag" --no-tune >> "$log/publish.log" 2>&1
  fi
  python -m hypermd.publish --retune "hyper_md.$tag" --iterations 2 --test "$test_dir" >> "$log/retune.log" 2>&1 &
  local retune=$!
  # shellcheck disable=SC2086  # the extra settings are several override words
  python -m hypermd.fit experiment="$experiment" stage=cascade init_from="hyper_md.$tag" data.build_workers=1 \
    stages.cascade.epochs=5 threads=1 $extra run_dir="runs/cascade/hyper_md.$tag" >> "$log/cascade.log" 2>&1
  python -m hypermd.publish "runs/cascade/hyper_md.$tag" --tag "${tag}_cascade" >> "$log/publish.log" 2>&1
  wait "$retune"
  local grid
  grid=$(python -c "
from hypermd import zoo
d = zoo.entries()['hyper_md.$tag'].denoise
print(f\"refine_iterations=0,4,8,16 refine_sigma_r={d['refine_sigma_r']} refine_flat_angle={d['refine_flat_angle']} refine_light_ratio=0,2.75\")")
  # shellcheck disable=SC2086  # the grid is several FIELD=V1,V2 words
  python -m hypermd.publish --retune "hyper_md.${tag}_cascade" --iterations 2 --grid $grid --test "$test_dir" >> "$log/publish.log" 2>&1
  python runs/zoo_wide_mid_long2/backfill_start_chain.py
}
