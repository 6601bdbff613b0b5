# MLS smoothing (R 6x), then the wide surface stage.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - mls-smoothing: {search_radius: 6x}
  - surface: {max_distance: 5x, trim_edges: true, free_space: true, free_space_tolerance: 2x,
              skip_without_keyframes: true}
