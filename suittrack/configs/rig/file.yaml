# Any rig from an anipose / Pose2Sim calibration TOML.   rig.path=<toml> [rig.image_size=[w,h]]
type: file
path: ???
image_size: null    # [w, h] rescales every camera's K
