# The moving-edge tracker, one section per stage (suittrack/track/config.py: each section's dataclass documents its
# fields; this file is tested equal to their defaults). Override as tracker.search.range=4, tracker.edges.mode=grey.
edges:
  mode: grey               # grey (grey-level ridge masks, the default) or binary (threshold + thinning, the paper)
  threshold: 150.0
  orientations: 72
  mask_size: 5
  line_width_px: 2.0
  roi_margin_px: 24
sites:
  step_px: 5.0
  curve_step_m: 0.004
  spacing_fraction: 0.45
  min_spacing_px: 4.0
  cross_margin: 1.0
  crease_margin: 1.5       # line widths from a box's vertical edge (no effect on cylinders)
  min_cos: 0.25
  reselect: true           # false: the first round's sites carried into the later rounds, re-projected
search:
  range: 6
  choice: strongest        # or nearest: the response maximum nearest to the prediction
  mask_threshold: null     # null: 0.3 (binary) or 0.08 (grey)
  relative_threshold: 0.35 # grey: at most this fraction of the lines' median response in the frame (blur); 0: fixed
  min_threshold: 0.004     # its floor
  mu: [0.5, 0.5]
solve:
  rounds: 3
  gn_iters: 3
  prior: constant_velocity
  hold_lost: true           # a lost segment's own joint: no velocity for two frames
  damping: 0.001
  ridge: 0.001
  robust: true
  prior_weight: 200.0
  max_step_rad: 0.15
  min_sigma_px: 0.3
  segment_sites: 0          # >0: segments with this many residuals weighted by their own robust scale
coarse:
  enabled: true
  translation_m: 0.06
  translation_step_m: 0.01
  translation_levels: 1      # every 1 cm of the grid (2: the grid at 2 cm, then the 3 x 3 at 1 cm around its winner)
  angle_deg: 12.0
  angle_step_deg: 2.0
  tilt: false              # the whole body also tilted about the two horizontal axes through the root
  site_stride: 2
  vertical_m: 0.03         # search the root's height +- this first (under half the ring spacing); 0: off
  blur_px: 3.0
  fast_velocity_deg: 14.0  # a predicted joint change above this (deg/frame): the angles searched over 1.2x it ...
  fast_gain: 1.2
  fast_max_deg: 45.0       # ... up to this, in 10 steps each way
outlines:
  enabled: false
  range: 10
  step_m: 0.02
  threshold: 0.02
  blur_px: 4.0
  weight: 0.3              # their weights besides the (edges / outlines) scale ratio squared
loss:
  good_fraction: 0.4
  residual_px: 2.5
  sigma_px: 1.5            # lost when the robust scale of the normal residuals exceeds this (pure noise: 2.6)
  segment_min_sites: 12    # a segment with fewer candidate sites is unseen; one with more is judged on its own sites
  jump_ratio: 3.0          # lost when the mean residual jumps over this many times the item's residual level (0: off)
  jump_floor_px: 0.3       # ... and over this
  level_rate: 0.2          # the level: running mean of the residuals of frames not lost
  min_seen_fraction: 0.4   # lost when fewer of the segments than this are seen
crosses:
  enabled: false           # joint cross and edge tracking (labelled crosses as 2-D rows in the Gauss-Newton steps)
  on_doubt: true           # ... or only in a frame the edges alone leave lost or with a segment lost, kept if better
  rounds: 1                # the last rounds that carry the cross rows, step by step in torch (0: all)
  correct_offsets: true    # a segment labelled one ring off is moved back before the rounds (crosses-only steps)
  correct_iters: 4
  min_support: 5           # a confident offset: this many crosses prefer it ...
  min_margin: 2.0          # ... and its score beats the next best by this
  keep_margin: 1.0         # a segment whose best offset (0 too) wins by less gives no cross rows that frame
  max_offset: 1
  sigma_cross_px: 0.1      # cross rows weigh (sigma_edge / sigma)^2: four-armed crosses ...
  sigma_tee_px: 0.35       # ... and T-junctions
  reject_px: 40.0
refind:
  enabled: true            # a lost limb (the frame holding) searched again from the images, the rest of the pose kept
  grid_deg: 20.0           # its angle grids' spacing
  hypotheses: 4            # best hull fits per grid refined by the tracker
  max_calls: 50            # most re-finds per sequence
  twist_aliases: true      # also from its parent spun by one meridian (a thigh's or upper arm's grid repeats so)
  parents: true            # where nothing better is found, again with its parent (a forearm's upper arm, a shank's thigh)
start:                     # the first frames after a start (no velocity yet): a wider coarse search
  frames: 2
  translation_m: 0.16
  angle_deg: 30.0
  angle_step_deg: 3.0
  vertical_m: 0.05
  tilt: true               # the coarse search tilts the whole body too (coarse.tilt)
  roi_margin_px: 48
  prior_weight: 5.0        # a prediction without velocity is no better than the search's start
  passes: 2                # coarse search and rounds, each from the last pass's pose
  position: true           # each pass first searches the root's position on one 3-D grid (height with x, y) ...
  position_step_m: 0.02    # ... every 2 cm over +-translation_m horizontally ...
  height_step_m: 0.01      # ... and every 1 cm over +-vertical_m in height
  on_loss: both            # a frame lost later: searched again so, from its prediction and from the last pose
refit:                     # the suit's lengths and radii per segment re-estimated online from the edges (option)
  enabled: false
  radial: true             # the radii too
  every: 5                 # frames between two rebuilds of the model ...
  prior: 20000.0           # information of the model's own dimensions, px^2 per scale^2
  max_change: 0.1          # each scale within 1 +- this
  min_change: 0.003        # ... where some scale moved by this
threads: 1                 # torch and OpenCV intra-op threads (0: leave them); 1 measured faster on 2 busy cores
kernel_threads: 0          # threads of the compiled kernels' parallel loops (0: all cores, or one for a small frame)
kernel_serial_below: 10000 # with kernel_threads 0: one thread below this many curve samples x views x items
kernels: auto              # the hot loops: numba (compiled CPU kernels), torch (eager, any device) or auto
