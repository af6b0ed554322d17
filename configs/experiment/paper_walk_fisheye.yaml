# @package _global_
# paper_walk (100 frames of the walk, flat shading, exact model) seen by five 180-degree fisheye cameras at
# 1280x960 (rig=ring5_fisheye), rendered as cube maps remapped to the lens.
defaults:
  - override /motion: walk
  - override /rig: ring5_fisheye
  - override /render: flat
name: paper_walk_fisheye
frames: 100
fps: 30
