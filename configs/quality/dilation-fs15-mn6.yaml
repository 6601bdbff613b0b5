# Dilation with fits of at least 6 points, free space 1.5 spacings wide.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - voxel-grid-dilation: {search_radius: 10x, voxel_size: 1x, iterations: 5, min_neighbors: 6,
                          trim_edges: true, free_space: true, free_space_tolerance: 1.5x,
                          skip_without_keyframes: true, keep_input: true}
