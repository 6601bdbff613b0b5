# slampost's default chain until 2026-12-24 (docs/PIPELINE.md, "Choosing the default chain"):
# the "previous" column of scripts/quality-benchmark.
chain:
  - statistical: {k: 50, std: 1.8}
  - visibility: {skip_without_keyframes: true}
  - trajectory-clearance: {robot: true, skip_without_keyframes: true}
  - voxel-grid-dilation: {search_radius: 10x, voxel_size: 1x, iterations: 5, trim_edges: true,
                          free_space: true, skip_without_keyframes: true, keep_input: true}
