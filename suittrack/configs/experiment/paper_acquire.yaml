# @package _global_
# The paper's section 5.1 and figure 3 (row 1): the suit model acquired from a six-camera capture of the
# calibration pose, then paper_walk tracked with it. The template that seeds the acquisition is the default
# suit; every dimension is then measured from the crosses. Add body=subject2 for a person of other proportions.
defaults:
  - /rig@capture.rig: ring6
  - /motion@capture.motion: calibration
  - override /motion: walk
  - override /rig: ring5
  - override /render: flat
name: paper_acquire
frames: 100
fps: 30
capture:
  frames: 1
