#!/usr/bin/env bash
# The `mid` learning curve continued: N_D of the 40-epoch mid run (stage-1 store entry ede52128fd328fe4, the
# stage 1 of the *.wide_mid models) trained 20 more epochs with a warm restart of the cosine schedule at a
# quarter of its first learning rate (5e-4 -> 5e-6), then hyper_md's stages 2-3 on it (the stage-1 store
# holds the continued N_D under a key that hashes its start, so the second command reuses it).
# Run from the repository root:  bash zoo/train_zoo_wide_mid_long.sh   (logs in runs/zoo_wide_mid_long/).
# An interrupted run resumes by running this again (each fit resumes its run folder's last.ckpt).
set -euo pipefail
export OMP_NUM_THREADS=1
# The start is the committed runs/curve/mid/stage1/final.ckpt, byte for byte the stage-1 store entry
# ede52128fd328fe4 these runs used (the store key of a continued stage 1 hashes its start's content, so either
# path gives the same key). The continued N_D is committed as runs/curve/mid_cont/stage1/final.ckpt.
CONT="init_from=runs/curve/mid/stage1/final.ckpt stages.stage1.epochs=20 stages.stage1.lr=5e-4"
mkdir -p runs/zoo_wide_mid_long
python -m hypermd.fit experiment=learning_curve model.kwargs.preset=mid $CONT hydra.run.dir=runs/curve/mid_cont \
  >> runs/zoo_wide_mid_long/curve.log 2>&1
python -m hypermd.fit experiment=zoo_wide_mid model=hyper_md $CONT hydra.run.dir=runs/zoo_wide_mid_long/hyper_md \
  >> runs/zoo_wide_mid_long/hyper_md.log 2>&1
