#!/usr/bin/env bash
# The loss A/B (docs/loss.md): mid_cont7_fresh's N_D (the default's stage 1) continued 10 epochs of 200k cached
# patches (copies=3 cache) at lr 1e-4 with the paper's MSE and with the per-patch distance, then each N_D alone as
# a zoo row measured held out with hyper_md.wide_mid_fresh's schedule (zoo/nd_alone.sh), as
# hyper_md_no_hypernet.wide_mid_fresh7 was. From the repository root:
#   bash runs/loss_ab/driver.sh stage1 mse|distance|p125|p15      (about 18 minutes on one thread)
#   bash runs/loss_ab/driver.sh nd_alone mse|distance|p125|p15
# (p125, p15: the distance to the power 1.25, 1.5)
set -euo pipefail
export OMP_NUM_THREADS=1
L=$2
case "$L" in
  mse|distance) LOSS="stages.stage1.loss=$L" ;;
  p125) LOSS="stages.stage1.loss=distance stages.stage1.loss_power=1.25" ;;
  p15) LOSS="stages.stage1.loss=distance stages.stage1.loss_power=1.5" ;;
  *) echo "unknown arm $L" >&2; exit 2 ;;
esac
S="data.noise.copies=3 init_from=runs/curve/mid_cont7_fresh/stage1/final.ckpt stages.stage1.epochs=10 stages.stage1.lr=1e-4 data.samples_per_epoch=200000 $LOSS"
case "$1" in
  stage1)
    # shellcheck disable=SC2086
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $S threads=1 hydra.run.dir=runs/curve/mid_cont8_$L \
      >> runs/loss_ab/stage1_$L.log 2>&1 ;;
  nd_alone)
    # shellcheck source=zoo/nd_alone.sh
    . zoo/nd_alone.sh
    nd_alone zoo_wide_mid runs/loss_ab hyper_md_no_hypernet_$L wide_mid_cont8_$L "$S" hyper_md.wide_mid_fresh ;;
esac
