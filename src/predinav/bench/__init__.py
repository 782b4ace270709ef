"""``predinav bench``: the model's performance figures, measured side by side in one process.

``run.py`` holds the sections (kernel, step, recognition, memory, cache), ``peers.py`` the peer
timed beside the model (RatInABox's motion update), ``pruning.py`` the branch-and-bound grid
search that only the bench runs, and ``report.py`` the table and the JSON.
"""

from predinav.bench.report import format_table, write_json
from predinav.bench.run import (
    RECOGNITION_SIZES,
    BenchConfig,
    bench_cache,
    bench_kernel,
    bench_recognition,
    bench_step,
    kernel_contexts,
    machine_info,
    run_bench,
)

__all__ = [
    "RECOGNITION_SIZES",
    "BenchConfig",
    "bench_cache",
    "bench_kernel",
    "bench_recognition",
    "bench_step",
    "format_table",
    "kernel_contexts",
    "machine_info",
    "run_bench",
    "write_json",
]
