"""The sections of ``predinav bench``: every performance figure, side by side in one process.

Sections (the JSON keys):

- ``kernel``: the reference and the fast grid search (Eq. 2 and 5) on the same inputs: 360 head
  directions x 121 grid cells, contexts rendered by the simulator in ``loop``; ms each, their
  ratio, the largest score difference, whether the argmax agrees.
- ``step``: the full step (render, cues, localisation, graph upkeep) over 2,000 exploration steps
  on ``loop`` with the fast kernel, timed on a second pass (``warm_up_s``: the first, untimed):
  steps per second and the model's share of the time, and ``ratio_to_ratinabox``, the step rate
  over the peer's (below).
- ``peers``: RatInABox's ``Agent.update()`` rate, timed right after the step section in the same
  process (``peers.py``): an anchor for machines whose absolute speeds differ severalfold.
- ``recognition``: query time and recall@1 against the exhaustive search for N = 100, 1,000 and
  10,000 stored place cells of a large random block world rendered by the simulator.
- ``memory``: bytes per stored place cell, and the traced peak of the 10,000-cell case.
- ``cache``: the first fast call in a fresh process, twice, with an empty Numba cache directory
  (the first process compiles, the second loads what the first wrote).
- ``machine``: CPU, cores, load, versions.

Timings are medians of repeated calls, in CPU time of the one thread that runs them (the machine
may be shared); nothing here asserts a time.
"""

from __future__ import annotations

import math
import os
import platform
import subprocess
import sys
import tempfile
import time
import tracemalloc
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from predinav.bench.peers import ratinabox_rate, ratio_to_peer
from predinav.context import Context
from predinav.errors import PredinavError

RECOGNITION_SIZES: tuple[int, ...] = (100, 1000, 10000)


@dataclass(frozen=True)
class BenchConfig:
    """How much to measure. ``quick`` is for CI-sized runs (fewer repetitions and queries; the
    same sizes, so that every key is filled).

    kernel_pairs: (stored, observed) context pairs of the kernel section.
    kernel_repeats: timed repetitions of the fast search per pair (the reference runs once).
    steps: exploration steps of the step section.
    queries: recognition queries per size.
    ratinabox_updates: timed ``Agent.update()`` calls of the RatInABox peer.
    seed: seeds the generated world, the poses, the perception noise and the peer's motion.
    """

    kernel_pairs: int = 3
    kernel_repeats: int = 20
    steps: int = 2000
    queries: int = 40
    ratinabox_updates: int = 5000
    seed: int = 0

    fresh_cache: bool = True
    """Measure the cache with an empty Numba cache directory (the first process compiles
    everything: tens of seconds); quick runs use the project's own cache, already warm."""

    def __post_init__(self) -> None:
        for name in ("kernel_pairs", "kernel_repeats", "steps", "queries", "ratinabox_updates"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise PredinavError(f"BenchConfig.{name} must be an int >= 1, got {value!r}")

    @classmethod
    def quick(cls) -> BenchConfig:
        return cls(
            kernel_pairs=1,
            kernel_repeats=3,
            steps=100,
            queries=2,
            ratinabox_updates=1000,
            fresh_cache=False,
        )


_clock = time.thread_time
"""Every figure is timed in CPU time of the calling thread: on a machine shared with other jobs
the wall clock measures the others too (all kernels here run in the calling thread)."""


def _median_ms(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(max(1, repeats)):
        t0 = _clock()
        fn()
        times.append(_clock() - t0)
    return 1e3 * float(np.median(times))


# --------------------------------------------------------------------------------------------
# machine
# --------------------------------------------------------------------------------------------


def machine_info() -> dict:
    """CPU model, cores, load and the versions that matter for these figures."""
    import numba
    import scipy

    cpu = platform.processor() or "unknown"
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    cpu = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        usable = os.cpu_count()
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:  # pragma: no cover
        load = []
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "load_average": load,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "scipy": scipy.__version__,
    }


# --------------------------------------------------------------------------------------------
# kernel
# --------------------------------------------------------------------------------------------


def _module_offsets(size: int = 11, spacing: float = 0.3) -> np.ndarray:
    """The grid cells' movements m_g of an N x N module (Sec. 4.4), (N*N, 2) BU."""
    half = size // 2
    ii, jj = np.meshgrid(np.arange(size) - half, np.arange(size) - half, indexing="ij")
    return spacing * np.stack([ii.ravel(), jj.ravel()], axis=1).astype(float)


def kernel_contexts(n_pairs: int, seed: int) -> list[tuple[Context, Context]]:
    """(stored, observed) pairs from ``loop``: the stored context is the view at one step of the
    route, turned into the place frame (rotated by the true heading, as a place cell stores it),
    the observed one the egocentric view 12 steps later (a small movement and turn away)."""
    from predinav.sim import Simulation, load_scenario

    sim = Simulation(load_scenario("loop"), seed=seed)
    follower = sim.route_follower()
    views: list[tuple[Context, float]] = []
    step = 0
    while True:
        views.append((sim.observe().context, sim.true_pose.heading))
        command = follower.next_command(sim.true_pose)
        if command is None:
            break
        sim.apply(command)
        step += 1
    n = len(views)
    picks = np.linspace(0.1 * n, 0.8 * n, n_pairs).astype(int)
    pairs = []
    for k in picks:
        stored, heading = views[k]
        observed, _ = views[min(k + 12, n - 1)]
        pairs.append((stored.rotated(heading), observed))
    return pairs


def bench_kernel(cfg: BenchConfig) -> dict:
    """Reference vs fast grid search, 360 x 121, on the same contexts."""
    from predinav.bench.pruning import PruningGridScorer
    from predinav.model.fast_kernels import FastGridScorer, FieldCache
    from predinav.model.kernels import ReferenceGridScorer

    headings = np.deg2rad(np.arange(360.0))
    offsets = _module_offsets()
    alpha_prime = 0.4
    ref_ms, fast_ms, full_ms, cold_ms, diffs, agree, cues, field_bytes, blocks = (
        [], [], [], [], [], [], [], [], []
    )
    for stored, observed in kernel_contexts(cfg.kernel_pairs, cfg.seed):
        ref = ReferenceGridScorer(stored.types, stored.xy, alpha_prime)
        t0 = _clock()
        a_ref = ref(observed.types, observed.xy, headings, offsets)
        ref_ms.append(1e3 * (_clock() - t0))
        cache = FieldCache(2)
        # the full (H, G) matrix through the score fields
        full = FastGridScorer(stored.types, stored.xy, alpha_prime, cache=cache)
        t0 = _clock()
        a_full = full(observed.types, observed.xy, headings, offsets)
        cold_ms.append(1e3 * (_clock() - t0))
        full_ms.append(
            _median_ms(
                lambda f=full, o=observed: f(o.types, o.xy, headings, offsets), cfg.kernel_repeats
            )
        )
        # the search: branch and bound over head directions (same fields)
        search = PruningGridScorer(stored.types, stored.xy, alpha_prime, cache=cache,
                                   key=full.key)  # fmt: skip
        a_search = search(observed.types, observed.xy, headings, offsets)
        fast_ms.append(
            _median_ms(
                lambda f=search, o=observed: f(o.types, o.xy, headings, offsets),
                cfg.kernel_repeats,
            )
        )
        blocks.append(search.last_evaluated_blocks)
        diffs.append(float(np.max(np.abs(a_full - a_ref))))
        best = int(np.argmax(a_ref))
        agree.append(bool(np.argmax(a_full) == best and np.argmax(a_search) == best))
        cues.append((len(stored), len(observed)))
        field_bytes.append(cache.nbytes)
    ref_mean, fast_mean = float(np.mean(ref_ms)), float(np.mean(fast_ms))
    return {
        "reference_ms": ref_mean,
        "fast_ms": fast_mean,
        "speedup": ref_mean / fast_mean if fast_mean > 0 else math.inf,
        "max_score_diff": float(np.max(diffs)),
        "argmax_agrees": bool(all(agree)),
        "fast_full_ms": float(np.mean(full_ms)),
        "fast_full_speedup": ref_mean / float(np.mean(full_ms)),
        "fast_first_call_ms": float(np.mean(cold_ms)),
        "blocks_evaluated": f"{np.mean(blocks):.1f} of {math.ceil(headings.size / 8)}",
        "pairs": len(cues),
        "cues_stored_observed": cues,
        "field_bytes_per_cell": int(np.mean(field_bytes)),
        "search": "360 x 121",
        "note": "fast_ms: the search (branch and bound over heading blocks, exact at the argmax); "
        "fast_full_ms: every (H, G) entry through the fields; max_score_diff: of the full "
        "matrix; argmax_agrees: both against the reference",
    }


# --------------------------------------------------------------------------------------------
# the other compiled paths, each beside its plain reference
# --------------------------------------------------------------------------------------------

FAST_PATH_CELLS = 1000
"""Place cells of the graph whose shortest paths are timed."""


def _pair_timing(reference: Callable[[], object], fast: Callable[[], object], repeats: int,
                 equal: bool) -> dict:  # fmt: skip
    ref_ms = _median_ms(reference, max(1, repeats // 4))
    fast_ms = _median_ms(fast, repeats)
    return {
        "reference_ms": ref_ms,
        "fast_ms": fast_ms,
        "speedup": ref_ms / fast_ms if fast_ms > 0 else math.inf,
        "equal": bool(equal),
    }


def _chain_graph(n: int, seed: int):
    """A navigation graph of ``n`` place cells along a random walk, with a closure link back to
    an earlier cell every 10 cells (the shape the recognition gate searches)."""
    from predinav.model.graph import NavigationGraph

    rng = np.random.default_rng([seed, 0x6A7])
    graph = NavigationGraph()
    one = np.zeros(1, np.int8), np.zeros((1, 2))
    ids = [graph.add_place_cell(*one).id for _ in range(n)]
    for a, b in zip(ids[:-1], ids[1:], strict=True):
        graph.link(a, b, rng.uniform(-1.0, 1.0, 2))
    for b in ids[20::10]:
        graph.link(int(rng.integers(0, b - 10)), b, rng.uniform(-3.0, 3.0, 2))
    return graph


def bench_fast_paths(cfg: BenchConfig) -> dict:
    """Eq. 4 over 360 headings (the place cell activity of Eq. 1: NumPy reference against the
    compiled pairs), the recognition gate's shortest paths over 1,000 place cells (Python
    Dijkstra against the compiled one) and the cue detection of a planar range scan (Python
    loops against compiled ones), each on the same inputs, with whether the outputs are equal."""
    from predinav.model.fast_kernels import place_cell_activity_gathered
    from predinav.model.kernels import place_cell_activity_numpy
    from predinav.sensors.adapter import geometric_cues, geometric_cues_reference
    from predinav.sensors.scan import RangeScan, ScanContextParams
    from predinav.sim import Simulation, load_scenario

    headings = np.deg2rad(np.arange(360.0))
    alpha = 1.0
    act_ref, act_fast, act_equal = [], [], True
    for stored, observed in kernel_contexts(cfg.kernel_pairs, cfg.seed):
        args = (observed.types, observed.xy, stored.types, stored.xy, headings, alpha)
        equal = np.array_equal(place_cell_activity_numpy(*args),
                               place_cell_activity_gathered(*args))  # fmt: skip
        t = _pair_timing(lambda a=args: place_cell_activity_numpy(*a),
                         lambda a=args: place_cell_activity_gathered(*a), cfg.kernel_repeats,
                         bool(equal))  # fmt: skip
        act_equal &= t["equal"]
        act_ref.append(t["reference_ms"])
        act_fast.append(t["fast_ms"])
    ref, fast = float(np.mean(act_ref)), float(np.mean(act_fast))
    activity = {"reference_ms": ref, "fast_ms": fast, "speedup": ref / fast, "equal": act_equal,
                "headings": 360}  # fmt: skip

    graph = _chain_graph(FAST_PATH_CELLS, cfg.seed)
    src = FAST_PATH_CELLS // 2
    a, b = graph.reach_from_reference(src), graph.reach_from(src)
    same = list(a) == list(b) and all(
        np.array_equal(a[c].position, b[c].position) and a[c].length == b[c].length for c in a
    )
    paths = _pair_timing(lambda: graph.reach_from_reference(src), lambda: graph.reach_table(src),
                         cfg.kernel_repeats, same)  # fmt: skip
    paths["place_cells"] = FAST_PATH_CELLS

    sim = Simulation(load_scenario("loop"), seed=cfg.seed)
    rays = sim.eye.scan(sim.world, sim.true_pose)
    scan = RangeScan(rays.angles, np.where(np.isfinite(rays.ranges), rays.ranges, 0.0),
                     float(sim.vision.max_range))  # fmt: skip
    params = ScanContextParams(detector="segments", hit_spacing=0.25, interpolate_hits=True)
    r, f = geometric_cues_reference(scan, params), geometric_cues(scan, params)
    cues = _pair_timing(lambda: geometric_cues_reference(scan, params),
                        lambda: geometric_cues(scan, params), cfg.kernel_repeats,
                        bool(np.array_equal(r.types, f.types) and np.array_equal(r.xy, f.xy)))
    cues["beams"] = int(scan.angles.size)
    return {
        "place_cell_activity": activity,
        "shortest_paths": paths,
        "scan_cues": cues,
        "note": "reference against fast on the same inputs in this process; equal: the outputs "
        "are the same bit for bit",
    }


# --------------------------------------------------------------------------------------------
# step
# --------------------------------------------------------------------------------------------


def bench_step(cfg: BenchConfig) -> dict:
    """The full step over ``cfg.steps`` exploration steps on ``loop`` (the route is followed
    again from the start when it ends), timed on a second pass: the first one, untimed, loads
    or compiles every kernel the run reaches (a loop closure's, a new place cell's), which in a
    fresh install would otherwise be counted as stepping."""
    t_warm = _clock()
    _exploration(cfg)
    warm_up = _clock() - t_warm
    total, t_model, place_cells = _exploration(cfg)
    return {
        "steps": cfg.steps,
        "steps_per_s": cfg.steps / total,
        "ms_per_step": 1e3 * total / cfg.steps,
        "model_share": t_model / total,
        "place_cells": place_cells,
        "kernel": "fast",
        "warm_up_s": warm_up,
    }


def _exploration(cfg: BenchConfig) -> tuple[float, float, int]:
    """One pass of the step section: (total s, model s, place cells at the end)."""
    from predinav.model.navigator import Navigator
    from predinav.model.params import GridModuleParams, NavigatorParams
    from predinav.sim import Simulation, load_scenario

    params = NavigatorParams(grid_modules=(GridModuleParams(kernel="fast"),))
    sim = Simulation(load_scenario("loop"), seed=cfg.seed)
    follower = sim.route_follower()
    nav = Navigator(params)
    t_model = 0.0
    t0 = _clock()
    for _ in range(cfg.steps):
        obs = sim.observe()
        t1 = _clock()
        nav.step(obs.context)
        t_model += _clock() - t1
        command = follower.next_command(sim.true_pose)
        if command is None:
            follower = sim.route_follower()
            command = follower.next_command(sim.true_pose)
        if command is not None:
            sim.apply(command)
    return _clock() - t0, t_model, len(nav.graph)


# --------------------------------------------------------------------------------------------
# recognition and memory
# --------------------------------------------------------------------------------------------


def random_block_world(rng: np.random.Generator, size: int = 160, density: float = 0.12):
    """A large random block world: a walled square of ``size`` BU, blocks scattered with
    ``density``, 70 % green and 10 % of each other colour."""
    from predinav.sim.world import World

    grid = np.zeros((size, size), np.int8)
    placed = rng.random((size, size)) < density
    colours = rng.choice([1, 2, 3, 4], size=(size, size), p=[0.7, 0.1, 0.1, 0.1])
    grid[placed] = colours[placed]
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = 1
    return World(grid)


class PlaceSet:
    """Stored places of a generated world: poses (N, 3) and their contexts in the place frame."""

    def __init__(self, n: int, seed: int) -> None:
        from predinav.sim.agent import Pose
        from predinav.sim.vision import Eye

        self.rng = np.random.default_rng(seed)
        self.world = random_block_world(self.rng)
        self.eye = Eye()
        self.poses = np.zeros((n, 3))
        self.contexts: list[Context] = []
        for i in range(n):
            x, y = self._free_point()
            h = float(self.rng.uniform(0, 2 * math.pi))
            self.poses[i] = (x, y, h)
            ego = self.eye.observe(self.world, Pose(x, y, h), self.rng).context
            self.contexts.append(ego.rotated(h))

    def _free_point(self) -> tuple[float, float]:
        size = self.world.width
        while True:
            x, y = self.rng.uniform(1.0, size - 1.0, 2)
            if self.world.is_free(float(x), float(y), 0.3):
                return float(x), float(y)

    def revisit(self, n: int) -> tuple[Context, float]:
        """A view from near a stored place (within 0.5 BU, heading within 0.5 rad of its
        stored one), and the heading prior a navigator would have (the true heading, with a
        3 degree drift)."""
        from predinav.sim.agent import Pose

        i = int(self.rng.integers(n))
        x, y, h = self.poses[i]
        r, a = self.rng.uniform(0, 0.5), self.rng.uniform(0, 2 * math.pi)
        qx, qy = x + r * math.cos(a), y + r * math.sin(a)
        if not self.world.is_free(qx, qy, 0.05):
            qx, qy = x, y
        qh = h + float(self.rng.uniform(-0.5, 0.5))
        ctx = self.eye.observe(self.world, Pose(qx, qy, qh), self.rng).context
        return ctx, qh + math.radians(float(self.rng.normal(0.0, 3.0)))


def bench_recognition(cfg: BenchConfig) -> tuple[dict, dict]:
    """Query time and recall@1 for each size, and the memory figures of the largest."""
    from predinav.model.recognition import PlaceRecognizer

    places = PlaceSet(max(RECOGNITION_SIZES), cfg.seed)
    out: dict = {}
    memory: dict = {}
    for n in RECOGNITION_SIZES:
        tracing = n == max(RECOGNITION_SIZES)
        if tracing:
            tracemalloc.start()
        rec = PlaceRecognizer()
        for i in range(n):
            rec.add(i, places.contexts[i])
        q_ms, hits, truth, ex_ms, evaluated = [], 0, 0, [], []
        queries = [places.revisit(n) for _ in range(cfg.queries)]
        if tracing:
            # the peak of storing and of one query of each kind; the timed queries below run
            # untraced (tracemalloc slows every allocation it sees)
            ctx, prior = next(((c, h) for c, h in queries if len(c)), (None, None))
            if ctx is not None:
                rec.query(ctx, 1, heading=prior)
                rec.query_exhaustive(ctx, 1, heading=prior)
            _, peak = tracemalloc.get_traced_memory()
            tracemalloc.stop()
        for ctx, prior in queries:
            if len(ctx) == 0:
                continue
            rec.query(ctx, 1, heading=prior)  # warm (compiled code, caches)
            t0 = _clock()
            got = rec.query(ctx, 1, heading=prior)
            q_ms.append(1e3 * (_clock() - t0))
            evaluated.append(rec.last_evaluated)
            t0 = _clock()
            best = rec.query_exhaustive(ctx, 1, heading=prior)
            ex_ms.append(1e3 * (_clock() - t0))
            hits += bool(got and best and got[0][0] == best[0][0])
            truth += bool(best) and best[0][1] > 0
        count = max(1, len(q_ms))
        out[str(n)] = {
            "query_ms": float(np.median(q_ms)) if q_ms else math.nan,
            "recall_at_1": hits / count,
            "exhaustive_ms": float(np.median(ex_ms)) if ex_ms else math.nan,
            "queries": len(q_ms),
            "exact_scored": float(np.mean(evaluated)) if evaluated else 0.0,
            "heading_window_deg": rec.params.window_deg,
        }
        if tracing:
            model_bytes = sum(c.types.nbytes + c.xy.nbytes for c in places.contexts[:n])
            memory = {
                "bytes_per_place_cell": (rec.nbytes + model_bytes) / n,
                "recognizer_bytes_per_place_cell": rec.nbytes / n,
                "context_bytes_per_place_cell": model_bytes / n,
                "cues_per_place_cell": float(np.mean([len(c) for c in places.contexts[:n]])),
                "peak_traced_bytes_10000": int(peak),
                "note": "tracemalloc sees NumPy's allocations, not Numba's temporaries",
            }
    return out, memory


# --------------------------------------------------------------------------------------------
# numba's on-disk cache
# --------------------------------------------------------------------------------------------

_FIRST_CALL = """
import time
t0 = time.process_time()
import numpy as np
from predinav.model.fast_kernels import FastGridScorer
rng = np.random.default_rng(0)
s = FastGridScorer(rng.integers(0, 3, 60), rng.uniform(-4, 4, (60, 2)), 0.4)
h = np.deg2rad(np.arange(360.0))
g = 0.3 * np.stack(np.meshgrid(np.arange(-5, 6), np.arange(-5, 6)), -1).reshape(-1, 2)
s(rng.integers(0, 3, 40), rng.uniform(-4, 4, (40, 2)), h, g)
s(rng.integers(0, 3, 40), rng.uniform(-4, 4, (40, 2)), h[:20], g[:9])
print(1e3 * (time.process_time() - t0))
"""


def bench_cache(fresh: bool = True) -> dict:
    """Import plus the first full and small searches in a fresh process, twice. With ``fresh``
    the Numba cache directory starts empty: the first process compiles, the second reads what
    the first wrote; otherwise both use the project's cache."""
    out: dict = {"fresh_cache_dir": bool(fresh)}
    with tempfile.TemporaryDirectory(prefix="predinav-numba-") as cache_dir:
        env = dict(os.environ)
        if fresh:
            env["NUMBA_CACHE_DIR"] = cache_dir
        for name in ("first_process_ms", "second_process_ms"):
            res = subprocess.run(
                [sys.executable, "-c", _FIRST_CALL],
                env=env,
                capture_output=True,
                text=True,
                check=False,
                timeout=600,
            )
            try:
                out[name] = float(res.stdout.strip().splitlines()[-1])
            except (IndexError, ValueError):
                out[name] = math.nan
                out["error"] = res.stderr.strip()[-500:]
    return out


# --------------------------------------------------------------------------------------------
# the whole bench
# --------------------------------------------------------------------------------------------


RELAXATION_SIZES: tuple[int, ...] = (1000, 10000)


def bench_relaxation(cfg: BenchConfig) -> dict:
    """The map relaxation's cost per loop closure (``model.posegraph.relaxation_cost``): a
    relaxed chain of N place cells with 2 % loop closures, one more closure, relaxed again from
    the estimate (CPU seconds of the process, gate included), with SciPy and, where installed
    and not ``quick``, GTSAM."""
    from predinav.model.posegraph import relaxation_cost

    try:
        import gtsam  # noqa: F401
    except ImportError:
        has_gtsam = False
    else:
        has_gtsam = True
    out: dict = {"loop_fraction": 0.02}
    for n in RELAXATION_SIZES:
        row = {"scipy_per_closure_s": relaxation_cost(n, 0.02, cfg.seed, backend="scipy")}
        row["gtsam_per_closure_s"] = (
            relaxation_cost(n, 0.02, cfg.seed, backend="gtsam")
            if has_gtsam and cfg.fresh_cache
            else None
        )
        out[str(n)] = row
    if not has_gtsam:
        out["note"] = 'GTSAM is not installed: pip install "predinav[posegraph]"'
    elif not cfg.fresh_cache:
        out["note"] = "quick run: GTSAM not timed"
    return out


def run_bench(
    cfg: BenchConfig | None = None, progress: Callable[[str], None] | None = None
) -> dict:
    """Run every section and return the nested result (the JSON of ``predinav bench``)."""
    cfg = cfg or BenchConfig()
    say = progress or (lambda _msg: None)
    result: dict = {
        "machine": machine_info(),
        "config": cfg.__dict__.copy(),
        "clock": "CPU time of the measuring thread (time.thread_time)",
    }
    say("kernel: reference and fast grid search, 360 x 121")
    result["kernel"] = bench_kernel(cfg)
    say("fast paths: Eq. 4, the gate's shortest paths and a scan's cues against their references")
    result["fast_paths"] = bench_fast_paths(cfg)
    say(f"step: {cfg.steps} exploration steps on loop")
    result["step"] = bench_step(cfg)
    say(f"peers: {cfg.ratinabox_updates} RatInABox Agent.update() calls")
    result["peers"] = ratinabox_rate(cfg.ratinabox_updates, cfg.seed)
    result["step"]["ratio_to_ratinabox"] = ratio_to_peer(
        result["step"]["steps_per_s"], result["peers"]["ratinabox_steps_per_s"]
    )
    say(f"recognition: N = {', '.join(map(str, RECOGNITION_SIZES))}")
    result["recognition"], result["memory"] = bench_recognition(cfg)
    say(f"relaxation: cost per loop closure, N = {', '.join(map(str, RELAXATION_SIZES))}")
    result["relaxation"] = bench_relaxation(cfg)
    say("cache: first call in two fresh processes")
    result["cache"] = bench_cache(cfg.fresh_cache)
    return result
