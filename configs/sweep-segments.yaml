# The study's second stage: the best combination of configs/sweep-fr2-desk.yaml (objective
# F-score at 0.02: voxel-grid dilation R 8x, voxel 2x, 3 iterations; the best statistical
# filter there, k 10 h 1.7, is listed too) on 65 tum-indoor-10m and 45 malaga-10m segments,
# against the raw maps. `scripts/sweep-report` turns it into docs/SWEEP.md's table and plot.
datasets:
  - preset: tum-indoor-10m
    seed: 1
    segments: {from: 0, to: 64, step: 1}
  - preset: malaga-10m
    seed: 1
    segments: {from: 0, to: 44, step: 1}
chain:
  - one-of: [none, {statistical: {k: 10, std: 1.7}}]
  - one-of: [none, {voxel-grid-dilation: {search_radius: 8x, voxel_size: 2x, iterations: 3}}]
evaluate:
  tau: [0.02, 0.05]
  crop: box
  crop_margin: 0.1
objective: fscore
