# A calibration board waved through the capture volume (synth.board_motion), then lying on the floor; with board=charuco.
_target_: synth.board_motion.board_wave
centre: [0.0, 0.0, 1.2]     # metres: the middle of the volume the pattern's centre moves in
extent: [1.5, 1.5, 0.7]     # metres: +- about centre
turns: 1.0                  # full turns of the face's azimuth over the clip (every ring camera sees it face on)
azimuth0_deg: 0.0
tilt_deg: 35.0              # tilt about the board's horizontal and vertical axes, up to
roll_deg: 30.0              # roll in its plane, up to
floor_frames: 5             # the last frames: face up on the floor, the pattern's centre at floor_centre
floor_centre: [0.0, 0.0]
seed: ${seed}
