#!/usr/bin/env bash
# Session driver (2026-12-24): once `bash zoo/train_zoo_wide_mid_p125.sh hyper_md` has published hyper_md.wide_mid_p125,
# its retune on one core beside its cascade on the other (the cascade's first pass does not depend on the schedule),
# as zoo/head_and_cascade.sh does.
set -euo pipefail
bash zoo/train_zoo_wide_mid_p125.sh retune &
retune=$!
bash zoo/train_zoo_wide_mid_p125.sh cascade
wait $retune
