# suittrack-synth: render a grid-suit sequence with ground truth.
#   suittrack-synth motion=walk rig=ring5 frames=100 out=data/walk
defaults:
  - body: suit
  - motion: walk
  - rig: ring5
  - render: flat
  - occluders: none
  - board: null      # board=charuco (or checkerboard) with motion=board_wave: a calibration capture
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

frames: 100
fps: 30
seed: 0
out: data/${hydra:runtime.choices.motion}-${hydra:runtime.choices.rig}-seed${seed}
overwrite: false
progress: true
out_format: png     # png: frames/<cam>/NNNNNN.png; video: videos/<cam>.mp4 (H.264, yuv420p, through PyAV)
video_crf: 18       # H.264 constant rate factor for out_format=video: 0 lossless .. 51; 18 visually lossless
start_delays: {}    # camera name -> frames it started late: its first N frames are not written (+start_delays.cam2=4)

hydra:
  run:
    dir: .
  sweep:
    dir: .
    subdir: .
  output_subdir: null
  job:
    chdir: false
