datasets:
  - {preset: fr2-desk, seed: 2, segments: [0, 1]}
  - {map: map.ply, reference: ref.ply}
chain:
  - one-of:
      - none
      - statistical: {k: [8, 20], std: {from: 0.5, to: 3.0, step: 0.5}, duplicates: [keep, merge]}
      - radius: {radius: {from: 2x, to: 4x, step: 1x}, min_neighbors: [1, 3]}
  - trajectory-clearance: {clearance: [3x, 6.5x], skip_without_keyframes: true}
  - one-of: [none, {radius: {radius: 4x, min_neighbors: 2}}, observations]
  - one-of:
      - none
      - voxel-grid-dilation: {search_radius: 6x, voxel_size: [1x, 1.5x], iterations: 1}
      - random-uniform-density: {search_radius: 4x, density: 20, seed: [0, 3]}
      - sample-local-plane: {search_radius: 4x, upsampling_radius: 1.2x, step: 0.6x, projection: orthogonal}
      - mls-smoothing
evaluate: {tau: [0.02, 0.05], crop: box, crop_margin: 0.1}
align: {method: se3, t_max_diff: 0.02}
objective: deviation
