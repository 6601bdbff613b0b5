# The default chain of 2026-12-25 (smoothed over 4x, voxels 0.75x, R 10x, 5 passes, fits of
# >= 5 points, free space 1.5x) with every output refined onto the surface fitted at it over 6x
# and dropped beyond 3x of every map point (docs/PIPELINE.md, "Choosing the default chain").
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - voxel-grid-dilation: {smooth_radius: 4x, search_radius: 10x, voxel_size: 0.75x, iterations: 5,
                          min_neighbors: 5, trim_edges: true, free_space: true,
                          free_space_tolerance: 1.5x, skip_without_keyframes: true,
                          keep_input: true, refine_radius: 6x, max_distance: 3x}
