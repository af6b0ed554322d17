# @package _global_
# Edge map: binary-thinned against grey-level edge mode of the moving edges.
# suittrack-run sweep=edge_mode            then: suittrack-report sweep=experiments/results/edge_mode
defaults:
  - _common

name: edge_mode

hydra:
  sweeper:
    params:
      tracker.edges.mode: binary,grey
