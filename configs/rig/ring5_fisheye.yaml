# Five cameras with 180-degree fisheye lenses (OpenCV's fisheye model, Kannala-Brandt k1..k4), 1280x960, on a
# 2.5 m circle 1.3 m high: 90 degrees from the axis lands on the image's left and right borders. The lens
# coefficients are a mild departure from an equidistant lens (about 4 % shorter radii at 90 degrees).
type: ring
n: 5
radius: 2.5
height: 1.3
target: [0.0, 0.0, 1.0]
hfov_deg: 180.0
azimuth0_deg: 0.0
image_size: [1280, 960]
lens: fisheye
distortion: [-0.02, 0.003, -0.0005, 0.00003]
