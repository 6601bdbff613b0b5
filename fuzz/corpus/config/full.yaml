align:                      # used with --gt
  method: sim3              # sim3 | se3 | per-axis | origin | none
  t_max_diff: 0.01          # s, timestamp association
  t_offset: 0.0
filters:                    # applied in this order
  - statistical: {k: 50, std: 1.8, duplicates: keep}    # duplicates: keep | merge
  - radius: {radius: 3x, min_neighbors: 4}
  - trajectory-distance: {max_distance: 50x}            # needs --keyframes
  - observations: {min: 3, attribute: observations}
  - viewing-distance: {max_distance: 5.0, attribute: first_keyframe}
upsample:
  method: voxel-grid-dilation   # off | none | sample-local-plane | random-uniform-density | voxel-grid-dilation
  search_radius: 4x
  order: 2                      # 0..3
  projection: simple            # none | simple | orthogonal
  voxel_size: 1x                # voxel-grid-dilation
  iterations: 2
  upsampling_radius: 1.5x       # sample-local-plane
  step: 0.5x
  density: 100                  # random-uniform-density
  seed: 0
  max_points: 20000000
evaluate:                   # used with --reference
  tau: [0.02, 0.05]         # F-score thresholds, reference units
  crop: box                 # none | box (the reference inside the map's box grown by crop_margin)
  crop_margin: 0.1
octomap:
  enabled: true
  resolution: 2x
  rays: true
  max_range: -1             # < 0: unlimited
  robot_radius: 3x
outputs:
  stages: false
