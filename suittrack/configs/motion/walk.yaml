# Procedural walking, centred on the capture volume.
_target_: synth.motion.walk
speed: 0.9          # m/s
cycle_s: 1.1        # one gait cycle (two steps)
heading_deg: 0.0
phase0: 0.0
arm_swing: 0.6
time_scale: 1.0     # play the motion this many times faster at the same fps (frame i: the motion at time_scale * i / fps)
