# Sample-local-plane with the edge trim, free space (2x) and the input kept.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - sample-local-plane: {trim_edges: true, free_space: true, free_space_tolerance: 2x,
                         skip_without_keyframes: true, keep_input: true}
