# suittrack-calibrate: a rig's calibration from one board video (or frame folder) per camera.
#   suittrack-calibrate data=captures/calib out=calibration.toml [board=charuco|checkerboard] [origin.frame=N]
# Defaults: suittrack.calibrate.config.CalibrateConfig (tests/calibrate/test_config.py compares them).
defaults:
  - board: charuco
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

data: ???       # a capture folder: videos/<camera>.mp4 ... or frames/<camera>/000000.png ...
out: ???        # the anipose / Pose2Sim TOML to write
overwrite: false
progress: true
cameras: null   # camera names to calibrate (each needs its video); null: every video or frame folder
frames: null    # null (all) or [start, stop]: the frames searched for the board
stride: 1       # detect in every stride-th frame
min_corners: 6  # fewer corners in a view is no detection
intrinsics:     # per camera, cv2.calibrateCamera on frames spread over the image
  max_frames: 40
  min_frames: 4
  grid: [4, 3]
  min_gap: 3
  fix_k3: true
  zero_tangent: false
  fix_principal_point: false   # true: the image centre, as aniposelib assumes
bundle:         # cameras and board poses refined together (scipy least_squares, robust loss)
  intrinsics: true
  loss: soft_l1
  f_scale_px: 1.0
  outlier_px: 2.0
  max_frames: 1000
  max_nfev: null     # scipy solver only
  solver: schur      # schur (Levenberg-Marquardt, Schur complement) or scipy (least_squares, LSMR: slow)
  max_iter: 100
origin:         # the world frame: the board face up on the floor in one frame (null: camera 0's frame)
  frame: null
  offset: [0.0, 0.0, 0.0]   # world position of the board's origin (the pattern's corner at its first square)

hydra:
  run:
    dir: .
  sweep:
    dir: .
    subdir: .
  output_subdir: null
  job:
    chdir: false
