# suittrack-export: a tracker output folder as BVH (Blender), TRC (OpenSim, Pose2Sim), C3D (Vicon, Visual3D), CSV,
# the OpenSim marker set of the TRC's markers, or the calibration TOML.
#   suittrack-export run=outputs/walk format=bvh
#   suittrack-export run=outputs/walk format=[bvh,trc,c3d,csv,markerset,toml] out=outputs/walk/exports
#   suittrack-export run=outputs/walk format=[trc,c3d] fill_gaps_max_frames=5 filter.cutoff_hz=6
# Lost frames are gaps (TRC and CSV: NaN, C3D: residual -1); the BVH gets interpolated poses and
# poses.filled.json listing them. Filling and filtering apply to the exports only (poses.npz stays raw) and are
# recorded in the run folder's run.json under "exports".
defaults:
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

run: ???          # the folder suittrack-track wrote (poses.npz, run.json)
format: bvh       # bvh | trc | c3d | csv | markerset | toml, or a list: format=[bvh,trc]
out: null         # a file (one format, its extension) or a folder; default: the run folder (poses.bvh, ...)
data: null        # the dataset folder (default: run.json's): calibration for toml, body.json for bvh with model gt
model: null       # the body model for bvh (default: run.json's; gt = the dataset's body.json)
bvh_units: m      # m (Blender imports at scale 1) or cm
c3d_units: mm     # POINT:UNITS of the C3D: mm (what Vicon, Qualisys, Visual3D write) or m
fill_gaps_max_frames: 0  # fill gaps of up to N lost frames by interpolation (0: none); longer ones stay gaps
fill_method: linear      # linear (slerp for the root rotation) | cubic (interpolating spline through valid frames)
filter:
  cutoff_hz: null # zero-phase Butterworth low-pass (scipy filtfilt) per stretch of valid frames; null: none
  order: 4        # order of each pass (the two passes give -6 dB at cutoff_hz)
overwrite: false

hydra:
  run:
    dir: .
  sweep:
    dir: .
    subdir: .
  output_subdir: null
  job:
    chdir: false
