# The surface stage trimmed at 5 spacings from the input, with the edge trim and free space (2x).
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - surface: {max_distance: 5x, trim_edges: true, free_space: true, free_space_tolerance: 2x,
              skip_without_keyframes: true, keep_input: true}
