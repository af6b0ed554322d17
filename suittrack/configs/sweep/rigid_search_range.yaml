# @package _global_
# issue 7: the search range on the rigid cylinder, one camera (experiment=rigid_mono, all 100 frames), with the
# per-site cap at 0.45 of the projected line spacing (the default: every range >= 5 px is cut to ~4-5 px there) and
# lifted (sites.spacing_fraction 2: the range really reaches J px, past the neighbouring ring 10 px away), each with
# the strongest candidate (eq. 1, ViSP's rule) and the nearest response peak.
# suittrack-run sweep=rigid_search_range            then: suittrack-report sweep=experiments/results/rigid_search_range
defaults:
  - _common
  - override /experiment: rigid_mono

name: rigid_search_range
frames: 100

hydra:
  sweeper:
    params:
      tracker.search.range: 4,6,8,10,12,14,16
      tracker.search.choice: strongest,nearest
      tracker.sites.spacing_fraction: 0.45,2.0
