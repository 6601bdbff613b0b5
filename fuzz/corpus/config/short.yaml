filters:
  - statistical: {k: 50, std: 1.8}
  - radius: {radius: 3x, min_neighbors: 4}
upsample: {method: off}
