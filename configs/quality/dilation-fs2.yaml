# The previous default with free space carved by rays 2 spacings wide (free_space_tolerance 2x).
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - voxel-grid-dilation: {search_radius: 10x, voxel_size: 1x, iterations: 5, trim_edges: true,
                          free_space: true, free_space_tolerance: 2x, skip_without_keyframes: true,
                          keep_input: true}
