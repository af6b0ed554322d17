"""Camera calibration from board videos (``suittrack-calibrate``): detection, intrinsics, extrinsics by bundle
adjustment, world origin."""
