# @package _global_
# Shared by every suittrack/configs/sweep/*.yaml (not a sweep itself): a Hydra multirun of suittrack-run with the joblib
# launcher, short sequences, no video, each run under experiments/results/<name>/runs/<override_dirname>.
# Full length: suittrack-run sweep=views frames=100 name=views_full  (then suittrack-report sweep=experiments/results/views_full)
defaults:
  - override /hydra/launcher: local    # joblib, n_jobs 1; hydra/launcher=cluster: Slurm through submitit

frames: 30
progress: false
video: false
out: ${hydra:sweep.dir}/${hydra:sweep.subdir}
overwrite: true   # a sweep run again replaces its own earlier runs (only finished suittrack-run outputs are replaced)

hydra:
  mode: MULTIRUN          # `suittrack-run sweep=NAME` is a multirun without -m
  callbacks:
    summary:              # at the end: the failed runs in one line, exit status 1 if any (a failed run does not stop the sweep)
      _target_: experiments.run.SweepSummary
  sweep:
    dir: experiments/results/${name}
    subdir: runs/${hydra:job.override_dirname}
  job:
    config:
      override_dirname:
        exclude_keys: [sweep, experiment, name, frames, progress, video, out, device, hydra.launcher.n_jobs]
