# A DeepMimic clip from pybullet_data/data/motions (needs the 'motions' extra), looped with the root motion carried on.
#   motion.clip=walk | run | humanoid3d_walk | /path/to/clip.txt
_target_: synth.motion.deepmimic
clip: walk
heading_deg: 0.0
loop_blend: 0.25    # seconds over which each loop's seam is eased in
repair: true       # ease the clip's internal discontinuities (humanoid3d_walk jumps at t = 0.6 s)
time_scale: 1.0     # play the motion this many times faster at the same fps (frame i: the motion at time_scale * i / fps)
