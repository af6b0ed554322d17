# @package _global_
# rigid_mono (suittrack/configs/experiment/rigid_mono.yaml) with Gaussian image noise, sigma 8 grey levels.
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
  edges:
    mode: grey
  sites:
    reselect: false        # as rigid_mono
  search:
    choice: nearest
  coarse:
    vertical_m: 0.06       # the height search spans more than a ring (5 cm): a shift by one ring moves the grid's end
                           # ring off the cylinder, so the score tells the rings apart (+-3 cm stays one ring off)
