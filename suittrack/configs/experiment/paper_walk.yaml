# @package _global_
# The paper's figure 2: walking, 100 frames, 5 views, 640x480, 30 fps, exact model, no noise.
defaults:
  - override /motion: walk
  - override /rig: ring5
  - override /render: flat
name: paper_walk
frames: 100
fps: 30
