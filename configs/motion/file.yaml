# Your own poses: an npz with pose (T, 24) and fps.   motion.path=<npz>
_target_: synth.motion.from_file
path: ???
