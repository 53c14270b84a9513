# Sourced by the zoo scripts, from the repository root: one stage 1 of the learning-curve line (docs/learning_curve.md).
#   curve_stage1 RUN_DIR LOGFILE "SETTINGS"
# python -m hypermd.fit experiment=learning_curve with the override words SETTINGS, THREADS torch threads (default 1),
# in RUN_DIR (run again, it resumes at the batch it stopped after), appending to LOGFILE.
curve_stage1() {
  local run=$1 log=$2 settings=$3
  mkdir -p "$(dirname "$log")"
  # shellcheck disable=SC2086  # the settings are several override words
  python -m hypermd.fit experiment=learning_curve $settings threads="${THREADS:-1}" hydra.run.dir="$run" >> "$log" 2>&1
}
