# @package _global_
# Robust (Tukey) weights on and off in the stacked least squares.
# suittrack-run sweep=robust            then: suittrack-report sweep=experiments/results/robust
defaults:
  - _common

name: robust

hydra:
  sweeper:
    params:
      tracker.solve.robust: true,false
