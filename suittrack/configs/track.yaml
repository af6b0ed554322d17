# suittrack-track: track a dataset or capture folder (frames/ or videos/), evaluate against its ground truth, plot and overlay.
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
frames: null    # null (all), N (the first N) or [start, stop]: world frames, after synchronisation
fps: null       # frame rate of image frames (videos: their containers'); null: gt.npz or meta.json, else 30 with a warning
sync:           # per-camera frame offsets (suittrack.io.sync.SyncConfig): camera's frame t+offset shows world time t
  offsets: {}   # camera name -> integer offset: +sync.offsets.cam2=-4 (a camera that started 4 frames late)
  estimate: false   # estimate the offsets from the silhouettes' epipolar tangents (printed, written to run.json)
  max_offset: 15    # frames searched either way
  max_frames: 300   # frames of each camera the estimate uses
  threshold: 40.0   # grey levels from the background that count as the body
  background: temporal   # temporal (per-pixel median over the clip) or image (each frame's median: plain backdrop)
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
