# A turn on the spot about the vertical (the paper's natural sequence: 90 degrees in 40 frames).
_target_: synth.motion.turn
angle_deg: 90.0
turn_frames: null   # default: all frames
heading_deg: 0.0
time_scale: 1.0     # play the motion this many times faster at the same fps (frame i: the motion at time_scale * i / fps)
