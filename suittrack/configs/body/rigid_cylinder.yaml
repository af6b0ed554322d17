# A rigid grid-printed cylinder (one segment, its pose the 6-DOF root): radius 0.15 m, height 0.6 m,
# 12 rings every 5 cm (centred on the height), 16 meridians, 12 mm lines. Origin at its centre, z along its axis;
# evaluation points centre, top and bottom (suittrack/body/build.py).
type: rigid_cylinder
name: rigid_cylinder
radius: 0.15          # metres, or [rx, ry] for an elliptic cylinder
height: 0.6
rings: 12
ring_spacing: 0.05
meridians: 16
meridian_offset_deg: 0.0
line_width: 0.012
root_dof: 6           # 6: free; 0: fixed at the world origin
