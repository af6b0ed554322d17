# @package _global_
# issue 7: a rigid grid box (0.3 x 0.2 x 0.5 m, 10 rings at 5 cm, 20 meridians 5 cm apart with the corners midway
# between two, 12 mm lines) seen by one camera at 3 m (640x480, fx = fy = 600), 100 frames of rigid_mono's smooth
# 6-DOF motion (0.29 m, 40 deg spin, 15 deg tilt). It starts turned 25 degrees about its axis, so the camera sees
# two faces throughout (the +x face from 25 to 65 degrees off its normal, the -y face from 65 to 25): a single
# face square to the camera is a plane, whose tilt one view hardly tells from a shift.
defaults:
  - override /body: rigid_box
  - override /motion: rigid
  - override /rig: mono
  - override /render: flat
name: rigid_box_mono
frames: 100
fps: 30
motion:
  start_rotation_deg: [0.0, 0.0, 25.0]
tracker:
  edges:
    mode: grey             # the grey ridge masks, as rigid_mono
  sites:
    reselect: false        # as rigid_mono
  search:
    choice: nearest        # the response peak nearest to the prediction
  coarse:
    vertical_m: 0.06       # the height search spans more than a ring (5 cm): a shift by one ring moves the grid's end
                           # ring off the box, so the score tells the rings apart
