# The study's first stage: a >= 25,000-combination sweep on the fr2-desk preset (docs/SWEEP.md).
# 5,031 filter settings (incl. none) x 5 upsampling settings (incl. none) = 25,155 combinations.
# h is swept over its whole range: from removing a third of the points (h 0.1) to removing
# none (every point is kept from about h 60 on fr2-desk); above h ~ 4 the filter only drops
# far gross outliers one by one, so most of those settings keep the same points and share
# their upsampling and evaluation (the sweep's shared computation).
datasets:
  - preset: fr2-desk
    seed: 1
chain:
  - one-of:                     # the outlier filter, or none
      - none
      - statistical: {k: [10, 20, 30, 50, 80], std: {from: 0.1, to: 100, step: 0.1}}
      - radius: {radius: [3x, 4x, 6x, 8x, 10x], min_neighbors: [1, 2, 3, 4, 5, 6]}
  - one-of:                     # the upsampler, or none
      - none
      - sample-local-plane: {search_radius: 4x, upsampling_radius: 1.5x, step: 0.75x}
      - random-uniform-density: {search_radius: 4x, density: 50}
      - voxel-grid-dilation: {search_radius: 8x, voxel_size: 2x, iterations: [1, 3]}
evaluate:
  tau: [0.02, 0.05]
  crop: box
  crop_margin: 0.1
objective: fscore
