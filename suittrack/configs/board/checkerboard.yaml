# A plain checkerboard: 9 x 6 squares of 12 cm (8 x 5 inner corners; one count odd, one even, so that its half
# turn is told by colour). Detected only when whole (cv2.findChessboardCornersSB).
kind: checkerboard
squares: [9, 6]
square_length: 0.12
marker_length: 0.09
dictionary: DICT_4X4_50
margin: 0.5
