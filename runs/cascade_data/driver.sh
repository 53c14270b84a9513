#!/usr/bin/env bash
# bash runs/cascade_data/driver.sh high|high_f2|low   (runs/cascade_data/RULE.md); logs in runs/cascade_data/
set -euo pipefail
export OMP_NUM_THREADS=1
L=runs/cascade_data
CASCADE_LOSS="stages.cascade.loss=distance stages.cascade.loss_power=1.25"
case "${1:-}" in
  high)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid stage=cascade init_from=hyper_md.wide_mid_p125 data.build_workers=1 \
      stages.cascade.epochs=5 stages.cascade.copies_per_mesh=6 threads=1 $CASCADE_LOSS \
      run_dir=runs/cascade/hyper_md.wide_mid_p125_c6 >> $L/high_fit.log 2>&1 ;;
  high_f2)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid stage=cascade init_from=hyper_md.wide_mid_p125 data.build_workers=1 \
      stages.cascade.epochs=5 stages.cascade.first_iterations=2 threads=1 $CASCADE_LOSS \
      run_dir=runs/cascade/hyper_md.wide_mid_p125_f2 >> $L/high_f2_fit.log 2>&1 ;;
  low)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=zoo_wide_mid data=mixed noise=paper data.noise.copies=3 stage=cascade \
      init_from=hyper_md.paper_mid data.build_workers=1 stages.cascade.epochs=5 stages.cascade.copies_per_mesh=6 \
      threads=1 $CASCADE_LOSS run_dir=runs/cascade/hyper_md.paper_mid_c6 >> $L/low_fit.log 2>&1 ;;
  *) echo "usage: bash runs/cascade_data/driver.sh high|high_f2|low" >&2; exit 2 ;;
esac
