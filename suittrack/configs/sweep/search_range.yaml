# @package _global_
# Search range of the 1-D moving-edge search along the normals, pixels (the grid's period bounds it: see DESIGN.md).
# suittrack-run sweep=search_range            then: suittrack-report sweep=experiments/results/search_range
defaults:
  - _common

name: search_range

hydra:
  sweeper:
    params:
      tracker.search.range: 2,4,6,8,10
