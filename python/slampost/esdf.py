"""The 3D distance field `slampost process` writes (esdf.bin; docs/PLANNING.md, "The ESDF")."""

import struct

import numpy as np

_MAGIC = b"SLPESDF1"
_HEADER = struct.Struct("<8s3Q4d")


def load_esdf(path):
    """Reads esdf.bin. Returns (distance, info): distance is a float32 numpy array of shape
    (nz, ny, nx), indexed [k, j, i] (x fastest in the file), in map units (metres once aligned),
    +inf where no cell of the box is occupied; info is a dict with resolution, origin (the lower
    corner of cell (0, 0, 0), a length-3 array) and shape (nx, ny, nz). The centre of cell
    (i, j, k) is origin + resolution * (i + 0.5, j + 0.5, k + 0.5)."""
    with open(path, "rb") as f:
        data = f.read()
    if len(data) < _HEADER.size or data[:8] != _MAGIC:
        raise ValueError(f"{path}: not a slampost ESDF (no SLPESDF1 header)")
    _, nx, ny, nz, res, ox, oy, oz = _HEADER.unpack_from(data)
    need = _HEADER.size + 4 * nx * ny * nz
    if len(data) != need:
        raise ValueError(f"{path}: {nx} x {ny} x {nz} cells need {need} bytes, the file has {len(data)}")
    d = np.frombuffer(data, dtype="<f4", offset=_HEADER.size).reshape(nz, ny, nx)
    return d, {"resolution": res, "origin": np.array([ox, oy, oz]), "shape": (nx, ny, nz)}
