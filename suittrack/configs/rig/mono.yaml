# One camera 3 m from the target (horizontally), 0.5 m above it, 640x480, fx = fy = 600 px, principal point at
# the image centre (the rigid-object case: rig=mono body=rigid_cylinder motion=rigid).
type: ring
n: 1
radius: 3.0
height: 1.5
target: [0.0, 0.0, 1.0]
fx: 600.0
fy: 600.0
azimuth0_deg: 0.0
image_size: [640, 480]
