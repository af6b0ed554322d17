# suittrack-export: a tracker output folder as BVH (Blender), TRC (OpenSim, Pose2Sim), CSV or the calibration TOML.
#   suittrack-export run=outputs/walk format=bvh
#   suittrack-export run=outputs/walk format=[bvh,trc,csv,toml] out=outputs/walk/exports
defaults:
  - override hydra/hydra_logging: disabled
  - override hydra/job_logging: disabled
  - _self_

run: ???          # the folder suittrack-track wrote (poses.npz, run.json)
format: bvh       # bvh | trc | csv | toml, or a list: format=[bvh,trc]
out: null         # a file (one format, its extension) or a folder; default: the run folder (poses.bvh, ...)
data: null        # the dataset folder (default: run.json's): calibration for toml, body.json for bvh with model gt
model: null       # the body model for bvh (default: run.json's; gt = the dataset's body.json)
bvh_units: m      # m (Blender imports at scale 1) or cm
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
