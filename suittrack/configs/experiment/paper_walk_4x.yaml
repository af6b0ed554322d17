# @package _global_
# paper_walk played four times as fast at the same 30 fps (motion.time_scale=4: speed 3.6 m/s, a running pace,
# cadence quadrupled): paper_walk's path through the ring in 25 frames, 12 cm a frame (issue 15).
defaults:
  - override /motion: walk
  - override /rig: ring5
  - override /render: flat
name: paper_walk_4x
frames: 25
fps: 30
motion:
  time_scale: 4.0
