# Six cameras with 180-degree fisheye lenses (rig=ring5_fisheye's lens, 1280x960) on a 2.5 m circle, alternately
# low and high (as ring6, for model acquisition in the calibration pose).
type: ring
n: 6
radius: 2.5
height: [0.6, 2.2]
target: [0.0, 0.0, 0.9]
hfov_deg: 180.0
azimuth0_deg: 0.0
image_size: [1280, 960]
lens: fisheye
distortion: [-0.02, 0.003, -0.0005, 0.00003]
