# A turn on the spot about the vertical (the paper's natural sequence: 90 degrees in 40 frames).
_target_: synth.motion.turn
angle_deg: 90.0
turn_frames: null   # default: all frames
heading_deg: 0.0
