# The default filters followed by the ray-cut mesh (docs/MESH.md), its own defaults.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - mesh: {}
