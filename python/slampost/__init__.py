"""slampost: post-processing of sparse visual-SLAM point-cloud maps, from Python.

numpy in and out over slampost's C++ library (pybind11). Clouds are slampost.Cloud objects whose
``points`` / ``colors`` / ``normals`` / ``attributes`` are numpy views (no copy); every function
that takes a cloud also takes an (N, 3) array (copied into float32). Trajectories are
slampost.Trajectory objects, (N, 8) TUM arrays (t x y z qx qy qz qw) or file paths.

Every filter and upsampler comes from the one stage registry that ``slampost process`` and
``slampost sweep`` use (``stage_types()``): the same parameters, defaults, ranges and messages.
Lengths are map units or "Nx" text (N times the median nearest-neighbour spacing of the stage's
input). Library errors raise InputError (bad files and data: file, line or byte offset, what was
expected) or ParameterError (bad parameters), both subclasses of slampost.Error and ValueError.
The GIL is released while the library computes; ``threads=0`` uses every core, and results are
the same for any thread count.

See docs/PYTHON.md and python/examples/filter_align_evaluate.py.
"""

from ._core import (  # noqa: F401
    AlignResult,
    Cloud,
    Error,
    EvalResult,
    InputError,
    OctoMap,
    OutOfMemory,
    ParameterError,
    ProcessResult,
    SimResult,
    StageResult,
    Trajectory,
    __version__,
    align,
    default_chain,
    evaluate,
    evaluate_projective,
    octomap,
    presets,
    process,
    read_cloud,
    read_model,
    read_trajectory,
    run_stage,
    simulate,
    stage_types,
    write_cloud,
    write_trajectory,
)

from . import _core
from .esdf import load_esdf  # noqa: F401 (esdf.bin, a numpy array)


def filter(type, cloud, keyframes=None, threads=0, **params):  # noqa: A001 (the CLI's name)
    return _core.filter(type, cloud, keyframes=keyframes, threads=threads, **params)


def upsample(cloud, method="voxel-grid-dilation", keyframes=None, threads=0, **params):
    return _core.upsample(cloud, method, keyframes=keyframes, threads=threads, **params)


def _stage_docs(role):
    """The registry's stages of one role, with every parameter's type, default and help."""
    lines = []
    for t in _core.stage_types():
        if t["role"] != role:
            continue
        lines.append(f"{t['name']}: {t['summary']}" + (" (needs keyframes)" if t["needs_keyframes"] else ""))
        for p in t["params"]:
            lines.append(f"    {p['name']} ({p['type']}, default {p['default']!r}): {p['help']}")
    return "\n".join(lines)


filter.__doc__ = (
    """Runs a filter stage of the registry on a cloud (a slampost.Cloud, or an (N, 3) array):
filter("statistical", cloud, k=50, std=1.0). Returns a StageResult: kept and removed (uint32
index arrays of the input, ascending), cloud (the kept points with their attributes),
parameters (resolved, lengths in map units), statistics, warnings, seconds.

Lengths take map units or "Nx" text (N times the median nearest-neighbour spacing of the
input). keyframes (a Trajectory in the map's frame, an (N, 8) TUM array or a path) for the
stages that need them. threads=0: every core; the result is the same for any count. The GIL is
released while the filter runs.

Filter stages and their parameters:
""" + _stage_docs("filter"))

upsample.__doc__ = (
    """Runs an upsampler of the registry on a cloud: method is an MLS method as PCL names it
(none = mls-smoothing, sample-local-plane, random-uniform-density, voxel-grid-dilation), the
surface stage or the mesh stage (needs keyframes). Returns a StageResult: cloud (the new cloud;
attributes copied from each output's source point), source (per output point, the input point
whose fit made it; MLS only), mesh_vertices and mesh_faces (the mesh stage's surface; else None),
parameters, statistics, warnings, seconds. Lengths, keyframes, threads and the GIL as filter().

Upsampler stages and their parameters:
""" + _stage_docs("upsampler"))


class SweepResult:
    """What a sweep made: rows (one dict per combination, in combination order, as
    results.json holds them), summary (as summary.json), csv (results.csv's text), markdown (the
    summary table) and resumed (combinations found in a resumed log)."""

    def __init__(self, d):
        self.rows = d["rows"]
        self.summary = d["summary"]
        self.csv = d["csv"]
        self.markdown = d["markdown"]
        self.resumed = d["resumed"]

    def to_dict(self):
        return {"rows": self.rows, "summary": self.summary, "resumed": self.resumed}

    def __repr__(self):
        return f"<slampost.SweepResult {len(self.rows)} combinations>"


def sweep(config, log=None, resume=False, threads=0):
    """A parameter sweep (the ``slampost sweep`` YAML schema, as a dict or YAML text): every
    combination of the chain's slot choices on every dataset, scored and timed.

    log: the resumable row log (rows.jsonl); ``resume=True`` continues it. None: a temporary
    log, removed afterwards. Returns a SweepResult.
    """
    if log is not None:
        return SweepResult(_core.sweep(config, log, resume=resume, threads=threads))
    import os
    import tempfile

    with tempfile.TemporaryDirectory(prefix="slampost-sweep-") as d:
        return SweepResult(_core.sweep(config, os.path.join(d, "rows.jsonl"), resume=False, threads=threads))


__all__ = [
    "AlignResult", "Cloud", "Error", "EvalResult", "InputError", "OctoMap", "OutOfMemory", "ParameterError",
    "ProcessResult", "SimResult", "StageResult", "SweepResult", "Trajectory", "align", "default_chain",
    "evaluate", "evaluate_projective", "filter", "octomap", "presets", "process", "read_cloud", "read_trajectory",
    "run_stage", "simulate", "stage_types", "sweep", "upsample", "write_cloud",
    "write_trajectory",
]

# Show the public names as slampost.X (tracebacks, repr, help()).
for _name in __all__:
    try:
        globals()[_name].__module__ = "slampost"
    except (AttributeError, TypeError):
        pass
del _name
