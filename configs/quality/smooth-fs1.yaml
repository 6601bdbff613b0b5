# The dilation on the map smoothed over 4 spacings, free space 1 spacing wide.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - voxel-grid-dilation: {smooth_radius: 4x, search_radius: 10x, voxel_size: 1x, iterations: 5,
                          trim_edges: true, free_space: true, free_space_tolerance: 1x,
                          skip_without_keyframes: true, keep_input: true}
