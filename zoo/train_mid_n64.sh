#!/usr/bin/env bash
# A probe of the patch size (docs/learning_curve.md, "64-node patches"): the zoo cuts 32-facet patches from the
# vertex 2-ring (conf/data/common.yaml: 2.5x faster than GCN-Denoiser's 64 on a CPU), and every later lever (more
# epochs, more data, fresh noise, a 3.5x wider N_D) has bought less than 0.1 degree of validation E_a. Here
# mid_cont7_fresh's N_D continues on 64-facet patches of the 3-ring (EdgeConv, pooling and the head do not depend on
# the node count, so the same weights load), 12 epochs of 200k class-balanced samples of new noise (copies 78-89, none
# seen before) with a cosine schedule from 2e-4, validated on the 64-node patches of the same centre facets as the
# learning curve's copies=3 subset: the same targets, so its numbers read against mid's 7.17 and large's 7.085.
# About twice mid's CPU time per patch: about 15 CPU-minutes per epoch; several sessions, each resuming at the batch
# it stopped after. Run from the repository root; the 64-node copies=3 patch cache must exist
# (python -m hypermd.prepare data=mixed noise=wide data.noise.copies=3 data.nodes=64 data.ring=3, about 10.5 GB).
#   bash zoo/train_mid_n64.sh stage1      the N_D (runs/curve/mid_n64_from_mid7); THREADS torch threads (default 1)
#   bash zoo/train_mid_n64.sh nd_alone    that N_D alone (from the stage-1 store), hyper_md_no_hypernet.wide_mid_n64, with
#                                         hyper_md.wide_mid_fresh7's schedule: against the 32-node mid and large N_D alone
#                                         (5.696 and 5.653 held out), the patch size is what differs
#   bash zoo/train_mid_n64.sh hyper_md    hyper_md's stages 2 + 3 on it over every cached 64-node patch of the three copies, its
#                                         schedule search beside its cascade (zoo/head_and_cascade.sh): hyper_md.wide_mid_n64(_cascade)
#   bash zoo/train_mid_n64.sh cascade     the same from the search on
set -euo pipefail
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1}
N64="model.kwargs.preset=mid init_from=runs/curve/mid_cont7_fresh/stage1/final.ckpt data.nodes=64 data.ring=3 data.noise.copies=3 stages.stage1.epochs=12 stages.stage1.lr=2e-4 data.samples_per_epoch=200000 data.fresh.patches_per_mesh=1024 data.fresh.first_copy=78"
# shellcheck source=zoo/curve_stage1.sh
. zoo/curve_stage1.sh
case "${1:-}" in
  stage1) curve_stage1 runs/curve/mid_n64_from_mid7 runs/zoo_mid_n64/stage1.log "$N64" ;;
  nd_alone)
    # shellcheck source=zoo/nd_alone.sh
    . zoo/nd_alone.sh
    mkdir -p runs/zoo_mid_n64
    nd_alone zoo_wide_mid runs/zoo_mid_n64 hyper_md_no_hypernet wide_mid_n64 "$N64" hyper_md.wide_mid_fresh7 ;;
  hyper_md|cascade)
    # shellcheck source=zoo/head_and_cascade.sh
    . zoo/head_and_cascade.sh
    HEAD_SETTINGS="data.nodes=64 data.ring=3" head_and_cascade wide_mid_n64 runs/curve/mid_n64_from_mid7/stage1/final.ckpt 3 \
      runs/zoo_mid_n64 "${THREADS:-2}" "$1" ;;
  *) echo "usage: bash zoo/train_mid_n64.sh stage1|nd_alone|hyper_md|cascade" >&2; exit 2 ;;
esac
