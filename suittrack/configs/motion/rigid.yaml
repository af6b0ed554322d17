# A smooth 6-DOF motion of the root from rest to rest (a rigid object; synth/motion.py: rigid): 0.29 m of translation,
# 40 degrees about the body's own axis and 15 degrees about a horizontal axis, on a minimum-jerk profile over the
# sequence (100 frames in experiment=rigid_mono).
_target_: synth.motion.rigid
start: [0.0, 0.0, 1.0]             # root position of frame 0 (the mono rig aims at [0, 0, 1])
start_rotation_deg: [0.0, 0.0, 0.0]
translation: [0.15, 0.2, 0.15]     # metres (|t| = 0.29 m)
spin_deg: 40.0                     # about the body's z axis (a cylinder's axis)
tilt_deg: 15.0                     # about tilt_axis, through the root
tilt_axis: [1.0, 1.0, 0.0]         # horizontal, 45 degrees between the camera's viewing direction and its side
profile: min_jerk                  # or raised_cosine
round_trip: false                  # true: out and back, at rest at both ends
duration_frames: null              # frames the motion lasts (null: the whole sequence; fewer frames play its start)
time_scale: 1.0                    # k times faster: the motion lasts duration_frames / k frames, then holds
