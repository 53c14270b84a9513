#!/usr/bin/env bash
# After the default's retune with the facet gate (python -m hypermd.publish --retune hyper_md.wide_mid_fresh7_cascade
# --iterations 2 --grid refine_iterations=0,4,8,16 refine_sigma_r=0.1 refine_flat_angle=5.0 refine_light_ratio=0,2.75
# network_facet_angle=0,4,6,8,12,16 --test ../shared/meshes/test): the default's test-set rows with its new schedule,
# two lanes of one thread each (the published pairs and the high-noise table; the synthetic tables), then both pages
# rewritten by the commands in their headers (every other record reused).
# (the body is runs/evaluate/default_rows.sh since 2026-12-23; the same commands)
exec bash "$(dirname "$0")/default_rows.sh" hyper_md.wide_mid_fresh7_cascade 11
