# Six cameras on a 3.5 m circle for model acquisition in the calibration pose.
type: ring
n: 6
radius: 3.5
height: 1.3
target: [0.0, 0.0, 1.0]
hfov_deg: 50.0
azimuth0_deg: 0.0
image_size: [640, 480]
