# @package _global_
# Motion speed: the walk played 1x, 2x, 3x faster at the same 30 fps (motion.time_scale; the same frame count walks k times as far).
# suittrack-run sweep=speed            then: suittrack-report sweep=experiments/results/speed
defaults:
  - _common

name: speed

hydra:
  sweeper:
    params:
      motion.time_scale: 1,2,3
