# A Slurm cluster through submitit (hydra-submitit-launcher, pip install -e .[dev]): every run of a sweep is one
# job of an array.   suittrack-run sweep=views hydra/launcher=cluster hydra.launcher.partition=NAME
# On one machine, the same plugin's local executor: hydra/launcher=submitit_local (tests/experiments).
defaults:
  - submitit_slurm

partition: null
timeout_min: 60
nodes: 1
tasks_per_node: 1
cpus_per_task: 4
gpus_per_node: 0       # 1 with device=cuda
mem_gb: 16
array_parallelism: 64
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
