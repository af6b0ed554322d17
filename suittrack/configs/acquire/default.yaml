# Model acquisition (suittrack.acquire.pipeline.AcquireConfig): cross detector, matching, model building.
# Lengths in pixels or metres as named; see the dataclasses' docstrings.
crosses: {}           # CrossConfig overrides, e.g. {threshold: 128}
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
assoc_px: [6.0, 4.0, 3.0, 3.0]
assoc_mm: [25.0, 12.0, 8.0, 8.0]
debias_passes: 2      # bias correction by synthesis (render the model, detect, subtract each cross's bias); 0: off
debias_px: 2.0        # a rendered detection within this of its model cross's projection gives that cross's bias
debias_blur_px: 0.0   # the capture's optical blur (Gaussian sigma, px), given to those renders
debias_renderer: synth.render.capture_renderer   # the renders' factory (cameras, images, blur_px) -> renderer, imported
                      # when debias_passes > 0; this one is the generator's and needs pip install 'suittrack[synth]'
