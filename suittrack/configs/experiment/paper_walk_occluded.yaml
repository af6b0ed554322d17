# @package _global_
# paper_walk (100 frames, 5 views, 30 fps) with a cluttered object (crossed textured planks with bright
# edges) in front of the suit in views 1 and 3, hiding 20 % of its silhouette there in every frame
# (suittrack/configs/occluders/clutter.yaml; the measured fractions are in data/gt.npz `occluded` and experiment.json).
defaults:
  - override /motion: walk
  - override /rig: ring5
  - override /render: flat
  - override /occluders: clutter
name: paper_walk_occluded
frames: 100
fps: 30
occluders:
  views: [1, 3]
  fraction: 0.2
