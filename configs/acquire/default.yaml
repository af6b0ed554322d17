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
