# The default filters followed by MLS sample-local-plane with its defaults.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - sample-local-plane: {}
