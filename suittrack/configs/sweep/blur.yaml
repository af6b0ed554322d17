# @package _global_
# Image blur: Gaussian blur of sigma 0 to 3 px, walking, 5 views.
# suittrack-run sweep=blur            then: suittrack-report sweep=experiments/results/blur
defaults:
  - _common

name: blur

hydra:
  sweeper:
    params:
      render.blur_px: 0,1,2,3
