# A rigid grid-printed box (one segment, its pose the 6-DOF root): 0.3 x 0.2 x 0.5 m, 10 rings every 5 cm
# (centred on the height: 2.5 cm from the top and bottom edges), 20 meridians 5 cm apart along the 1 m perimeter
# (phi is linear in perimeter length), offset 9 degrees (2.5 cm) so that every vertical edge lies midway between two
# meridians and no line runs along a corner, 12 mm lines. Origin at its centre, z along its height, x across its
# 0.3 m side; evaluation points centre, top and bottom (suittrack/body/build.py).
type: rigid_box
name: rigid_box
size: [0.3, 0.2, 0.5]     # side lengths x, y, z, metres
rings: 10
ring_spacing: 0.05
meridians: 20
meridian_offset_deg: 9.0  # of phi (360 degrees = the perimeter): 9 degrees = 2.5 cm
line_width: 0.012
root_dof: 6               # 6: free; 0: fixed at the world origin
