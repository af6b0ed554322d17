# suittrack-acquire: the suit model from a multi-view capture of the calibration pose (paper section 5.1).
#   suittrack-acquire data=data/calibration out=outputs/model.json
defaults:
  - acquire: default
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

data: ???
out: ???
frame: 0          # the frame of the capture to use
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
