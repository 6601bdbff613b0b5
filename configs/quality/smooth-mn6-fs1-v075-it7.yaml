# As smooth-mn6-fs1-v075 with 7 dilation passes (the same reach in spacings as 5 of 1x).
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - voxel-grid-dilation: {smooth_radius: 4x, search_radius: 10x, voxel_size: 0.75x, iterations: 7,
                          min_neighbors: 6, trim_edges: true, free_space: true,
                          free_space_tolerance: 1x, skip_without_keyframes: true, keep_input: true}
