# @package _global_
# Accuracy against the number of views: ring5's 5 m ring with 2 to 6 cameras (rig.n), walking.
# suittrack-run sweep=views            then: suittrack-report sweep=experiments/results/views
defaults:
  - _common

name: views

hydra:
  sweeper:
    params:
      rig.n: 2,3,4,5,6
