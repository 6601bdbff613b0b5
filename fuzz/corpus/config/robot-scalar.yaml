robot:                     ההההההההההההההההההההההה1
octomap:
  enabled: true
  resolution: 2x
  rays: true
  max_range: -1             # < 0: unlimited
  robot_radius: 3x
outputs:
  stages: false
