# A ChArUco board (suittrack.calibrate.board.BoardConfig): 8 x 6 squares of 14 cm (1.12 x 0.84 m, about A0),
# 4x4 ArUco markers of 10.5 cm; the top-left square is black. suittrack-calibrate and suittrack-synth board=charuco.
kind: charuco
squares: [8, 6]
square_length: 0.14
marker_length: 0.105
dictionary: DICT_4X4_50
margin: 0.5
