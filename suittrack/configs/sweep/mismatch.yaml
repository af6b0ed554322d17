# @package _global_
# Model mismatch: the rendered body's dimensions off by 0 to 3 % and its crosses jittered by 0, 5, 10 mm against the tracker's model (a 4 x 3 grid).
# suittrack-run sweep=mismatch            then: suittrack-report sweep=experiments/results/mismatch
defaults:
  - _common

name: mismatch

hydra:
  sweeper:
    params:
      render.dim_error_pct: 0,1,2,3
      render.cross_jitter_mm: 0,5,10
