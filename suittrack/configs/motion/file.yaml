# Your own poses: an npz with pose (T, 24) and fps.   motion.path=<npz>
_target_: synth.motion.from_file
path: ???
time_scale: 1.0     # play the motion this many times faster at the same fps (frame i: the motion at time_scale * i / fps)
