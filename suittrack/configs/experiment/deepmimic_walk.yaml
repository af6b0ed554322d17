# @package _global_
# The DeepMimic walking clip (pybullet_data), 100 frames, 5 views.
defaults:
  - override /motion: deepmimic
  - override /rig: ring5
name: deepmimic_walk
frames: 100
motion:
  clip: walk
