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
    ParameterError,
    ProcessResult,
    SimResult,
    StageResult,
    Trajectory,
    __version__,
    align,
    default_chain,
    evaluate,
    filter,
    octomap,
    presets,
    process,
    read_cloud,
    read_trajectory,
    run_stage,
    simulate,
    stage_types,
    upsample,
    write_cloud,
    write_trajectory,
)

from . import _core


def sweep(config, log=None, resume=False, threads=0):
    """A parameter sweep (the ``slampost sweep`` YAML schema, as a dict or YAML text): every
    combination of the chain's slot choices on every dataset, scored and timed.

    log: the resumable row log (rows.jsonl); ``resume=True`` continues it. None: a temporary
    log, removed afterwards. Returns a dict: rows (one dict per combination, as results.json),
    summary (as summary.json), csv (results.csv's text), markdown, resumed.
    """
    if log is not None:
        return _core.sweep(config, log, resume=resume, threads=threads)
    import os
    import tempfile

    with tempfile.TemporaryDirectory(prefix="slampost-sweep-") as d:
        return _core.sweep(config, os.path.join(d, "rows.jsonl"), resume=False, threads=threads)


__all__ = [
    "AlignResult", "Cloud", "Error", "EvalResult", "InputError", "OctoMap", "ParameterError",
    "ProcessResult", "SimResult", "StageResult", "Trajectory", "align", "default_chain",
    "evaluate", "filter", "octomap", "presets", "process", "read_cloud", "read_trajectory",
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
