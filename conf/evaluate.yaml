# python -m hypermd.evaluate [methods=[noisy,bnf,gnf,hyper_md.shared_cpu]] [tune=grid|search] [max_faces=30000] [report=docs/results.md]
# Runs every method on every test case, writes the paper's tables (Markdown + CSV), the denoised
# meshes and pictures to run_dir; rerunning with the same run_dir skips every finished result.
defaults:
  - testsets: paper
  - override hydra/job_logging: stdout
  - _self_

# Root of the real meshes; relative paths start from the directory the command was started in.
meshes_root: ${oc.env:HYPERMD_MESHES,../shared/meshes}
# noisy | a baseline (`python -m hypermd.denoise --list`; meshlab_* need pymeshlab) | a zoo name |
# a model file (.pt) or stage checkpoint (.ckpt), optionally LABEL:PATH.
# null: noisy + every core baseline + every zoo model present when the run starts.
methods: null
# Test sets (conf/testsets/: paper (default), high_noise, all): name -> {clean: FOLDER} (synthetic noise at
# `levels`, or the set's own `levels`; `noise: impulsive` displaces a `level` share of the vertices) or
# {clean: FOLDER, noisy: FOLDER} (published pairs).
# Gaussian sigma in mean edge lengths, added to the scale-normalized clean mesh (the paper: 0.1, 0.2, 0.3).
levels: [0.1, 0.2, 0.3]
noise_direction: normal
seed: 0
# none | grid | search: oracle-tune baselines per case against the ground truth (marked with a dagger in every
# table): grid keeps the best of each baseline's grid; search goes on from it along each axis whose end it picked,
# within the baseline's bounds, then tries midpoints around the best (hypermd/evaluation/oracle.py); BNF, GNF and BMF
# iteration counts are scored at every count up to the bound from one run per setting. It reuses the settings a
# stored grid result or an earlier search of the same case already ran (not along those iteration counts).
tune: none
# Baselines to tune when tune=grid or search (null: every baseline among the methods).
tuned_methods: null
# Grid overrides, e.g. {bnf: {sigma_r: [0.25, 0.35], outer_iterations: [10, 20]}}; default: each baseline's own grid.
grids: null
# Simple/complex per mesh name; else MANIFEST.tsv `kind`; else a sharp-crease heuristic.
kinds: null
# Mesh name patterns to keep (e.g. [block, "b*"]); null: all.
meshes: null
# Skip meshes with more faces (quick runs); null: no limit.
max_faces: null
# Outer iterations of every model (null: each model's validated default).
iterations: null
# cpu, cuda, ... for the models (null: cuda when available).
device: null
# Also compute E_surface (exact closest-point distance to the ground truth; slow on 100k faces).
surface: false
pictures: true
# Methods drawn in the case pictures, written as in `methods` (null: all of them; 20 panels are hard to read).
# Existing pictures are not redrawn for a new choice alone: add redraw_pictures=true.
picture_methods: null
# Synthetic levels that get pictures (null: all); published pairs and scans always do.
picture_levels: [0.2]
# Meshes above this many faces are drawn as a crop of this many faces (matplotlib: ~1 s per 10k faces).
picture_faces: 20000
# Draw every picture again, even of cases without new results (after a change to the drawing code); results
# whose denoised mesh is not in run_dir (records without meshes, e.g. a fresh clone) are then left out of them.
redraw_pictures: false
# Recompute the denoised meshes a pictured case's reused results have lost (records committed without their
# meshes, e.g. a fresh clone of runs/evaluate/wide), so its pictures show every method; the records are kept
# (a restored mesh whose E_a differs from its record's by more than 0.01 degrees is warned about).
restore_meshes: false
# Top of the error heatmaps' colour scale, degrees.
error_max: 30.0
# Also denoise and draw the real scans (no ground truth; times only).
scans: false
scans_dir: ${meshes_root}/scans
progress: true
# Worker processes for the missing results: 1 (in this process, one after another), N >= 2 (spawned local
# processes, each with a share of the torch threads; records say so and the time tables note it) or auto (one per core).
jobs: 1
# Also write a results page (tables, pictures, command) there, e.g. docs/results.md.
report: null
# Every artefact of a run goes here; rerunning with the same run_dir resumes it.
run_dir: ${hydra:runtime.output_dir}

hydra:
  help:
    app_name: hypermd.evaluate
    template: |
      python -m hypermd.evaluate [OVERRIDES]: the paper's tables for baselines and models side by side.

      Runs every method on every test case (seeded Gaussian noise on ${meshes_root}/test/clean and the
      published pairs of test/noisy), writes Table 2/3/4, per-category and per-pair E_a as Markdown and
      CSV, the denoised meshes and pictures to outputs/evaluate/<time>/; a rerun with run_dir= reuses results.

      Common overrides:
        methods=[noisy,gnf,hyper_md.shared_cpu,my:PATH/model.pt]   what to compare (default: all)
        tune=grid                     oracle-tune the baselines per case (marked with a dagger)
        tune=search                   ... and carry each grid axis past its end while the best sits there
        max_faces=30000 meshes=[block]   quick runs
        jobs=4                        compute 4 results at a time in local worker processes (auto: one per core)
        meshes_root=DIR               where test/clean and test/noisy are (or HYPERMD_MESHES)
        report=docs/results.md        also write a results page
        restore_meshes=true           recompute the meshes reused results lost, for their pictures
        hydra/launcher=slurm -m ...   submit sweeps to SLURM (pip install "hypermd[cluster]")
      Errors are one line; add --debug for the traceback.

      == Config (override any key as key=value) ==
      $CONFIG
  run:
    dir: outputs/evaluate/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/evaluate/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
