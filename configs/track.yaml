# suittrack-track: track a dataset folder, evaluate against its ground truth, plot and overlay.
#   suittrack-track data=data/walk out=outputs/walk
defaults:
  - tracker: default
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

data: ???
out: ???
model: gt       # gt (the dataset's body.json) or a path to a suit model file
init: null      # gt (frame 0 of gt.npz), auto (from the images), an npz with 'pose'; null: gt if the data has it, else auto
recover: true   # a lost frame is initialised again from its images (init=auto's machinery)
max_recoveries: 20
auto: {}        # suittrack.initialize.InitConfig options, e.g. {yaw_steps: 16}
device: cpu
video: true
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
