# @package _global_
# paper_acquire with fisheye lenses: the suit model acquired from six 180-degree fisheye cameras
# (rig=ring6_fisheye) in the calibration pose, then paper_walk tracked with it on rig=ring5_fisheye.
defaults:
  - /rig@capture.rig: ring6_fisheye
  - /motion@capture.motion: calibration
  - override /motion: walk
  - override /rig: ring5_fisheye
  - override /render: flat
name: paper_acquire_fisheye
frames: 100
fps: 30
capture:
  frames: 1
