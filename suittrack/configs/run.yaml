# suittrack-run: generate a sequence, track it and evaluate it.   suittrack-run experiment=paper_walk out=outputs/paper_walk
defaults:
  - body: suit
  - motion: walk
  - rig: ring5
  - render: flat
  - occluders: none
  - tracker: default
  - acquire: default
  - _self_
  - experiment: null   # after _self_: an experiment overrides everything above
  - sweep: null        # an ablation sweep (suittrack/configs/sweep/NAME.yaml: a multirun), after the experiment it varies
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled

name: custom
frames: 100
fps: 30
seed: 0
out: outputs/${name}
overwrite: false
progress: true
model: gt          # gt, a suit model file, or (with a capture section) the acquired model
init: gt           # gt, auto (from the images; see suittrack-track) or an npz with 'pose'
recover: true      # re-initialise lost frames from their images
auto: {}           # suittrack.initialize.InitConfig options
capture: null      # {rig, motion, frames}: acquire the model from this capture first (experiment=paper_acquire)
device: cpu
video: true

hydra:
  run:
    dir: .
  sweep:
    dir: .
    subdir: .
  output_subdir: null
  job:
    chdir: false
