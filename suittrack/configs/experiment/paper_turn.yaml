# @package _global_
# The paper's figure 3: a 90-degree turn about the vertical in 40 frames, 5 views.
defaults:
  - override /motion: turn
  - override /rig: ring5
  - override /render: flat
name: paper_turn
frames: 40
fps: 30
motion:
  angle_deg: 90.0
