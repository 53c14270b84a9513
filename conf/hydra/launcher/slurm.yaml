# SLURM through hydra-submitit-launcher (pip install "hypermd[cluster]"): every job of a multirun is one
# SLURM job, e.g.
#   python -m hypermd.fit -m model=hyper_md,gcn_denoiser hydra/launcher=slurm hydra.launcher.partition=gpu
#   python -m hypermd.evaluate -m tune=none,grid hydra/launcher=slurm hydra.launcher.gpus_per_node=0
# A job that SLURM stops at its time limit is resubmitted up to max_num_timeout times; its run folder is
# the same, so fit resumes from the stage's last.ckpt. Site settings (account, qos, constraint) go on the
# command line as hydra.launcher.<key>=... or into a copy of this file.
defaults:
  - submitit_slurm

timeout_min: 240          # per job; a Hyper-MD fit with the paper preset on one GPU takes about 1-2 h
nodes: 1
tasks_per_node: 1         # one process per job; for DDP on N GPUs set tasks_per_node=N and trainer=ddp trainer.devices=N
gpus_per_node: 1
cpus_per_task: 8          # patch batches are read by the data loader workers (data.num_workers)
mem_gb: 32
partition: null           # your cluster's partition (null: its default)
signal_delay_s: 120       # SIGUSR2 this long before the limit, so the job checkpoints and is requeued
max_num_timeout: 3
array_parallelism: 16     # jobs of one sweep running at once
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
