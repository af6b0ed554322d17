# The 9-segment, 24-DOF grid suit (suittrack/body/humanoid.py holds the defaults; override any key here).
# Lengths and profiles are given for ref_height and scaled by height / ref_height.
# No type key: the humanoid; body=rigid_cylinder, body=file or a type: segments tree choose another builder
# (suittrack/body/build.py).
name: suit
height: 1.75
ref_height: 1.75
lengths:
  torso: 0.52
  thigh: 0.43
  shank: 0.42
  upperarm: 0.29
  forearm: 0.26
  hip_width: 0.18
  shoulder_width: 0.40
  shoulder_drop: 0.05
  pelvis_below: 0.12
grid:
  ring_spacing: 0.08
  line_width: 0.016
  margin: 0.03
  meridians: {torso: 16, thigh: 8, shank: 8, upperarm: 6, forearm: 6}
