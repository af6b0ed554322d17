# A textured box (bright border and bars) in front of the suit, seen only by the listed cameras. Each frame it
# follows the body (anchor: the silhouette's centroid plus a seeded offset) and is scaled to hide `fraction` of
# the suit's silhouette; gt.npz `occluded (T, V)` holds the fraction measured on the render.
views: [1, 3]      # camera indices, rig order
kind: box          # box | clutter
fraction: 0.2      # of the suit's silhouette, per view and frame
distance: 1.0      # metres in front of the camera
seed: ${seed}      # shapes, textures, offsets
offset: [0.1, 0.2] # anchor offset range from the silhouette's centroid, x and y, in silhouette heights
