# Five cameras on a 5 m circle, 1.3 m high, aimed at the capture volume (tracking).
type: ring
n: 5
radius: 5.0
height: 1.3
target: [0.0, 0.0, 1.0]
hfov_deg: 40.0
azimuth0_deg: 0.0
image_size: [640, 480]
