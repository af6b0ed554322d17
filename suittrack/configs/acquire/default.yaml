# Model acquisition (suittrack.acquire.pipeline.AcquireConfig): cross detector, matching, model building.
# Lengths in pixels or metres as named; see the dataclasses' docstrings.
crosses: {}           # CrossConfig overrides, e.g. {threshold: 128}
deblur:               # DeblurConfig: the optical blur undone before the crosses are detected
  sigma_px: null      # null: estimated in every view (from the grid's edges); 0: off; else the blur's Gaussian sigma, px
  min_px: 0.75        # a view whose blur is under this is left as it is
  local_threshold: true            # the cross detector's on the views deconvolved (acquire.crosses on the others)
  fallback_radii: [4.0, 3.0, 5.0, 6.0]
matching:             # MatchConfig
  max_epipolar_px: 1.0
  max_reproj_px: 1.5
  min_link_support: 2
model:                # ModelConfig
  name: acquired
  line_width: 0.016   # printed line width, metres (crosses do not measure it)
  margin: null        # null: measured at the knees and elbows
  forward: null       # null: from the elbows' bend; else the direction the person faces, e.g. [1, 0, 0]
  min_component: 1
  min_bootstrap_arm_points: 12   # an arm of fewer unlabelled crosses is placed from the template, not measured
  arm_scales: [0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.15, 1.2, 1.25]   # template arm lengths tried (upper arm, forearm)
  arm_support_px: 1.5 # sigma of an arm cross's support by its nearest detection, px
  arm_min_cos: 0.3    # facing threshold of the arm crosses that count in that support
assoc_px: [6.0, 4.0, 3.0, 3.0]
assoc_mm: [25.0, 12.0, 8.0, 8.0]
debias_passes: 2      # bias correction by synthesis (render the model, detect, subtract each cross's bias); 0: off
debias_px: 2.0        # a rendered detection within this of its model cross's projection gives that cross's bias
debias_blur_px: 0.0   # the capture's optical blur (Gaussian sigma, px), given to those renders
debias_renderer: synth.render.capture_renderer   # the renders' factory (cameras, images, blur_px) -> renderer, imported
                      # when debias_passes > 0; this one is the generator's and needs pip install 'suittrack[synth]'
