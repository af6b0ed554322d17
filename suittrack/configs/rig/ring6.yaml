# Six cameras on a 3.5 m circle for model acquisition in the calibration pose, alternately low and high:
# a ring at one height makes every epipolar line run along the rings of the suit's grid, so a cross cannot be
# told from its neighbours on the same ring; alternating heights tilt the epipolar lines by about 25 degrees.
type: ring
n: 6
radius: 3.5
height: [0.6, 2.2]
target: [0.0, 0.0, 0.9]
hfov_deg: 50.0
azimuth0_deg: 0.0
image_size: [640, 480]
