# The moving-edge tracker (suittrack/track/config.py: TrackerConfig documents every field).
edge_mode: binary
threshold: 150.0
orientations: 72
mask_size: 5
line_width_px: 2.0
mask_threshold: null
mu: [0.5, 0.5]
search_range: 6
site_choice: strongest  # or nearest: the response maximum nearest to the prediction
spacing_fraction: 0.45
min_spacing_px: 4.0
site_step_px: 5.0
curve_step_m: 0.004
cross_margin: 1.0
crease_margin: 1.5     # line widths from a box's vertical edge (no effect on cylinders)
min_cos: 0.25
rounds: 3
gn_iters: 3
prior: constant_velocity
damping: 0.001
ridge: 0.001
robust: true
prior_weight: 200.0
max_step_rad: 0.15
min_sigma_px: 0.3
lost_good_fraction: 0.4
lost_residual_px: 2.5
lost_sigma_px: 1.5        # lost when the robust scale of the normal residuals exceeds this (pure noise)
segment_min_sites: 12      # a segment with fewer candidate sites is unseen; one with more is judged on its own sites
roi_margin_px: 24
coarse_search: true
coarse_translation_m: 0.06
coarse_translation_step_m: 0.01
coarse_angle_deg: 12.0
coarse_angle_step_deg: 2.0
coarse_site_stride: 2
coarse_vertical_m: 0.03   # search the root's height +- this first (under half the ring spacing); 0: off
outlines: false
outline_range: 10
outline_step_m: 0.02
outline_threshold: 0.02
outline_blur_px: 4.0
coarse_blur_px: 3.0
threads: 1               # torch and OpenCV intra-op threads (0: leave them); 1 measured faster on 2 busy cores
kernel_threads: 0        # threads of the compiled kernels' parallel loops (0: all cores)
kernels: auto             # mask responses: numba (compiled CPU kernel), torch (eager, any device) or auto
