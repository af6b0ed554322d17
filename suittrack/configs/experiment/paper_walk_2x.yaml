# @package _global_
# paper_walk played twice as fast at the same 30 fps (motion.time_scale=2: speed 1.8 m/s, cadence doubled):
# the same 3.3 s path through the ring in 50 frames, so every frame moves twice as far as in paper_walk.
# (frames=100 walks twice as far, 6 m, out to 2 m from camera 0.)
defaults:
  - override /motion: walk
  - override /rig: ring5
  - override /render: flat
name: paper_walk_2x
frames: 50
fps: 30
motion:
  time_scale: 2.0
