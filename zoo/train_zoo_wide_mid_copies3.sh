#!/usr/bin/env bash
# The next point of the data curve (docs/learning_curve.md): the default's N_D (runs/curve/mid_cont3_copies2, two
# noisy copies per level) continued 30 more epochs of 100k patches, warm restart at 3e-4, on three noisy copies per
# level (data.noise.copies=3: 3.84M distinct training patches; copies 0 and 1 are the noise of before, so a third of
# the data is new). The patch cache (about 8 GB) is built from scratch, since its key covers all copies. Its
# validation patches are the copies=3 config's subset of the 6 held-out training meshes.
# Run from the repository root:  bash zoo/train_zoo_wide_mid_copies3.sh stage1   (log in runs/zoo_wide_mid_copies3/).
# The fit resumes its run folder when run again, so an interrupted run goes on by running the same line.
# hyper_md's stages 2 + 3 and the cascade follow as in zoo/train_zoo_wide_mid_copies2.sh once the curve says the
# third copy paid (stage 2 + 3 over 3.84M features is about 190 CPU-minutes: a session of its own).
set -euo pipefail
export OMP_NUM_THREADS=1
L=runs/zoo_wide_mid_copies3
CONT="data.noise.copies=3 init_from=runs/curve/mid_cont3_copies2/stage1/final.ckpt stages.stage1.epochs=30 stages.stage1.lr=3e-4"
mkdir -p $L
case "${1:-}" in
  stage1)
    python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $CONT threads=1 \
      hydra.run.dir=runs/curve/mid_cont4_copies3 >> $L/stage1.log 2>&1 ;;
  *) echo "usage: bash zoo/train_zoo_wide_mid_copies3.sh stage1" >&2; exit 2 ;;
esac
