# The sweeps' default launcher: joblib on this machine, one run at a time (each run renders and tracks with torch
# threads); hydra.launcher.n_jobs=2 where cores are spare.
defaults:
  - joblib

n_jobs: 1
