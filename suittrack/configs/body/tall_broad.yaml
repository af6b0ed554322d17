# A third person in the suit (issue 17): 1.95 m tall and broad, with longer limbs than the default suit's
# proportions (the acquisition's template): wide shoulders and hips, a deep chest, long arms and legs.
# Lengths and profiles are given at ref_height and scaled by height / ref_height (x 1.114).
name: tall_broad
height: 1.95
ref_height: 1.75
lengths:
  torso: 0.51
  thigh: 0.45
  shank: 0.44
  upperarm: 0.31
  forearm: 0.28
  hip_width: 0.21
  shoulder_width: 0.46
  shoulder_drop: 0.05
  pelvis_below: 0.12
profiles:
  torso:
    - [-0.23, 0.11, 0.175]
    - [0.0, 0.115, 0.18]
    - [0.35, 0.105, 0.15]
    - [0.80, 0.12, 0.17]
    - [1.0, 0.075, 0.085]
  thigh: [[0.0, 0.092, 0.087], [1.0, 0.06, 0.055]]
  upperarm: [[0.0, 0.055, 0.053], [1.0, 0.044, 0.042]]
grid:
  ring_spacing: 0.08
  line_width: 0.016
  margin: 0.03
  meridians: {torso: 16, thigh: 8, shank: 8, upperarm: 6, forearm: 6}
