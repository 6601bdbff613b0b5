# The default filters followed by the ray-cut mesh (docs/MESH.md) on the map points first smoothed
# onto their own MLS surfaces over 4 spacings, triangles longer than 16 spacings removed.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - mesh: {smooth_radius: 4x, max_edge: 16x}
