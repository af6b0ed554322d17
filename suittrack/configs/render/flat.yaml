# Flat shading (the texture as is), plain background.
shading: flat
background: plain
background_level: 0.45
suit_level: 0.06
line_level: 0.94
noise_sigma: 0.0    # grey levels
blur_px: 0.0        # Gaussian sigma, pixels
cross_jitter_mm: 0.0
dim_error_pct: 0.0
texel_mm: 1.5
fisheye_oversample: 1.5   # a fisheye camera's cube-map faces: this many times its focal length
# Camera realism (issue 17), all off by default; see synth/sensor.py, synth/shutter.py, synth/calib_error.py,
# synth/cloth.py. The measured effects go into the dataset's meta.json under "realism".
exposure_s: 0.0           # shutter open time: the frame is the mean of sub-frames rendered across it (centred on t)
readout_s: 0.0            # rolling shutter: row r is exposed at t + r / H * readout_s
subframes: 0              # sub-frames per exposure / readout bands; 0: from the image motion (<= 1 px apart)
codec: none               # none | jpeg | h264: the dataset's frames are the decoded images
quality: 90               # jpeg: cv2 IMWRITE_JPEG_QUALITY 1..100; h264: crf = round(51 (100 - quality) / 100)
gain_spread: 0.0          # per-camera gain drawn uniformly in [1 - g, 1 + g]
vignetting: 0.0           # relative fall-off at the image corners: 1 - v (r / r_corner)^2
light_motion_deg_s: 0.0   # lit shading: the key light's azimuth turns at this rate (degrees per second)
shot_sigma: 0.0           # shot noise: sigma (grey levels) at full scale; variance noise_sigma^2 + shot_sigma^2 g / 255
calib_error_px: 0.0       # the written calibration perturbed: true 3-D points reproject with this RMS (px)
sync_jitter_ms: 0.0       # per-camera time offsets, Gaussian sigma (ms): camera v renders t + offset_v
cloth_slip_mm: 0.0        # the printed grid slides over the body by a smooth pose-driven field of this RMS (mm)
