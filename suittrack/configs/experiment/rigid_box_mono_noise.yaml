# @package _global_
# rigid_box_mono (suittrack/configs/experiment/rigid_box_mono.yaml) with Gaussian image noise, sigma 8 grey levels.
defaults:
  - override /body: rigid_box
  - override /motion: rigid
  - override /rig: mono
  - override /render: flat
name: rigid_box_mono_noise
frames: 100
fps: 30
motion:
  start_rotation_deg: [0.0, 0.0, 25.0]
render:
  noise_sigma: 8.0
tracker:
  edges:
    mode: grey
  sites:
    reselect: false        # as rigid_mono
  search:
    choice: nearest
  coarse:
    vertical_m: 0.06
