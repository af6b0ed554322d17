# suittrack-synth: render a grid-suit sequence with ground truth.
#   suittrack-synth motion=walk rig=ring5 frames=100 out=data/walk
defaults:
  - body: suit
  - motion: walk
  - rig: ring5
  - render: flat
  - occluders: none
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

frames: 100
fps: 30
seed: 0
out: data/${hydra:runtime.choices.motion}-${hydra:runtime.choices.rig}-seed${seed}
overwrite: false
progress: true

hydra:
  run:
    dir: .
  sweep:
    dir: .
    subdir: .
  output_subdir: null
  job:
    chdir: false
