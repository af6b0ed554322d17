# The arms-out calibration pose for model acquisition, held still.
_target_: synth.motion.calibration
shoulder_abd_deg: 85.0
hip_abd_deg: 8.0
elbow_flex_deg: 5.0
heading_deg: 0.0
