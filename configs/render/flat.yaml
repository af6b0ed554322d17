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
