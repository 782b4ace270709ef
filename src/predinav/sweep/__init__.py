"""Parameter sweeps: a TOML spec of points, run on an executor (Dask), one CSV row per run.

- ``spec``: the spec file, its checks and its points (:func:`load_spec`);
- ``paths``: parameters by dotted path in the parameter dataclasses;
- ``experiments``: the experiments a sweep runs, through their public functions;
- ``table``: the append-only results table (CSV) and resume;
- ``runner``: :func:`run_sweep` and the per-point :func:`run_point`;
- ``bench``: throughput with 1 and with N workers.

Nothing here imports Dask until a Dask executor is made (``predinav.parallel``).
"""

from predinav.sweep.runner import SweepReport, run_point, run_sweep
from predinav.sweep.spec import Point, SweepSpec, expand_scenario, load_spec, parse_spec
from predinav.sweep.table import ResultsTable

__all__ = [
    "Point",
    "ResultsTable",
    "SweepReport",
    "SweepSpec",
    "expand_scenario",
    "load_spec",
    "parse_spec",
    "run_point",
    "run_sweep",
]
