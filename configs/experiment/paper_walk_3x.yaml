# @package _global_
# paper_walk played three times as fast at the same 30 fps (motion.time_scale=3: speed 2.7 m/s, cadence
# tripled): the same 3.3 s path through the ring in 34 frames, every frame moving three times as far as in
# paper_walk. (frames=100 walks 8.9 m, through camera 0's position on the 5 m ring.)
defaults:
  - override /motion: walk
  - override /rig: ring5
  - override /render: flat
name: paper_walk_3x
frames: 34
fps: 30
motion:
  time_scale: 3.0
