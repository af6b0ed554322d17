# A second person in the suit, with proportions unlike the default suit's (the acquisition's template):
# shorter, longer legs and arms, a shorter torso, wider hips and shoulders.
name: subject2
height: 1.68
ref_height: 1.75
lengths:
  torso: 0.49
  thigh: 0.46
  shank: 0.44
  upperarm: 0.31
  forearm: 0.27
  hip_width: 0.20
  shoulder_width: 0.43
  shoulder_drop: 0.06
  pelvis_below: 0.11
grid:
  ring_spacing: 0.08
  line_width: 0.016
  margin: 0.03
  meridians: {torso: 16, thigh: 8, shank: 8, upperarm: 6, forearm: 6}
