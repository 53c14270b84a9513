# Sourced by the zoo scripts, from the repository root: N_D alone of a finished stage 1 as a zoo row.
#   nd_alone EXPERIMENT LOGDIR RUN TAG "STAGE-1 SETTINGS" SCHEDULE_FROM
# hyper_md_no_hypernet fitted with the stage-1 overrides SETTINGS (the stage 1 is found in the stage-1 store only if
# they are the very overrides its stage-1 step ran with), published as hyper_md_no_hypernet.TAG and measured on the
# held-out training meshes with the schedule of the entry SCHEDULE_FROM (so that rows compare networks, not
# schedules); then the training-time backfill. Logs LOGDIR/RUN.log and LOGDIR/publish_RUN.log.
nd_alone() {
  local experiment=$1 log=$2 run=$3 tag=$4 settings=$5 from=$6
  local test_dir=${HYPERMD_MESHES:-../shared/meshes}/test
  # shellcheck disable=SC2086  # the settings are several override words
  python -m hypermd.fit experiment="$experiment" model=hyper_md_no_hypernet $settings threads=1 \
    hydra.run.dir="$log/$run" >> "$log/$run.log" 2>&1
  python -m hypermd.publish "$log/$run" --tag "$tag" --no-tune >> "$log/publish_$run.log" 2>&1
  python -m hypermd.publish --retune "hyper_md_no_hypernet.$tag" --schedule-from "$from" --test "$test_dir" >> "$log/publish_$run.log" 2>&1
  python runs/zoo_wide_mid_long2/backfill_start_chain.py
}
