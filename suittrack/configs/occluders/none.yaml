# No occluders. occluders=box | clutter puts an object in front of the suit in chosen views (synth/occluders.py).
views: []          # camera indices, rig order
kind: box
fraction: 0.2
distance: 1.0
seed: ${seed}
offset: [0.1, 0.2]
