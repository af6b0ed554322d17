# @package _global_
# rigid_mono (configs/experiment/rigid_mono.yaml) with Gaussian image noise, sigma 8 grey levels.
defaults:
  - override /body: rigid_cylinder
  - override /motion: rigid
  - override /rig: mono
  - override /render: flat
name: rigid_mono_noise
frames: 100
fps: 30
render:
  noise_sigma: 8.0
tracker:
  edge_mode: grey
  site_choice: nearest
