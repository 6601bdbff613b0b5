# The default of 2026-12-25 (refine6x2-md3-eo4) without the density target (target_spacing: off),
# as it was before issue 46's density by target.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - voxel-grid-dilation: {smooth_radius: 4x, search_radius: 10x, voxel_size: 0.75x, iterations: 5,
                          min_neighbors: 5, trim_edges: true, edge_offset: 0.4, free_space: true,
                          free_space_tolerance: 1.5x, skip_without_keyframes: true,
                          keep_input: true, refine_radius: 6x, refine_iterations: 2,
                          max_distance: 3x, target_spacing: "off"}
