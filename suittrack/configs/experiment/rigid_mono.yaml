# @package _global_
# issue 7: a rigid grid cylinder (r 0.15 m, 0.6 m, 12 rings at 5 cm, 16 meridians, 12 mm lines) seen by one camera
# at 3 m (640x480, fx = fy = 600), 100 frames of a smooth 6-DOF motion (0.29 m, 40 deg spin, 15 deg tilt).
defaults:
  - override /body: rigid_cylinder
  - override /motion: rigid
  - override /rig: mono
  - override /render: flat
name: rigid_mono
frames: 100
fps: 30
tracker:
  edges:
    mode: grey             # the grey ridge masks: Zhang-Suen skeletons of these 2.4 px lines sit ~0.5 px off centre
  sites:
    reselect: false        # one rigid segment: the first round's sites, re-projected, serve the later rounds (1.24 mm
                           # against 1.28 on rigid_mono, 0.91 against 0.95 on rigid_box_mono; 2026-12-24)
  search:
    choice: nearest        # the response peak nearest to the prediction: a search reaching the next ring stays on
                           # its own
  coarse:
    vertical_m: 0.06       # the height search spans more than a ring (5 cm): a shift by one ring moves the grid's end
                           # ring off the cylinder, so the score tells the rings apart (+-3 cm stays one ring off)
