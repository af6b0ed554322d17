# A calibration board waved through the capture volume (synth.board_motion), then lying on the floor; with board=charuco.
_target_: synth.board_motion.board_wave
centre: [0.0, 0.0, 1.25]    # metres: the middle of the volume the pattern's centre moves in
extent: [1.6, 1.6, 0.95]    # metres: +- about centre (the board reaches the top and bottom of the images: principal points)
turns: 1.0                  # full turns of the face's azimuth over the clip (every ring camera sees it face on)
azimuth0_deg: 0.0
tilt_deg: 35.0              # tilt about the board's horizontal and vertical axes, up to
roll_deg: 30.0              # roll in its plane, up to
floor_frames: 5             # the last frames: face up on the floor, the pattern's centre at floor_centre
floor_centre: [0.0, 0.0]
seed: ${seed}
