# @package _global_
# Image noise: Gaussian grey-level noise of sigma 0 to 16 (8-bit grey levels), walking, 5 views.
# suittrack-run sweep=noise            then: suittrack-report sweep=experiments/results/noise
defaults:
  - _common

name: noise

hydra:
  sweeper:
    params:
      render.noise_sigma: 0,4,8,16
