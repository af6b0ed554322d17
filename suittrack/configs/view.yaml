# suittrack-view: a tracked sequence in the rerun viewer (pip install 'suittrack[viewer]').
#   suittrack-view run=outputs/walk                      # headless: writes outputs/walk/view.rrd (open: rerun FILE)
#   suittrack-view run=outputs/walk spawn=true frames=50 stride=2 downscale=2
defaults:
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

run: ???            # the folder suittrack-track wrote (poses.npz, run.json)
data: null          # the dataset folder (default: run.json's): calibration, frames, gt.npz
save: null          # an .rrd file; default <run>/view.rrd when no viewer is spawned
spawn: auto         # auto: a viewer where there is a display and no save=, else the file; true | false
frames: null        # all; N: the first N; [start, stop]
stride: 1           # every stride-th frame
images: true        # log the views' frames
downscale: 1        # images (and K, and the 2-D wireframe) at 1/downscale of their size
jpeg_quality: null  # null: PNG images; 1-100: JPEG (smaller files)
curve_step: 0.01    # grid curve sampling, metres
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
