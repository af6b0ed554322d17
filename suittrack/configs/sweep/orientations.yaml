# @package _global_
# Kernel bank: 72 against 180 oriented kernels.
# suittrack-run sweep=orientations            then: suittrack-report sweep=experiments/results/orientations
defaults:
  - _common

name: orientations

hydra:
  sweeper:
    params:
      tracker.edges.orientations: 72,180
