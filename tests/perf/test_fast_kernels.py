"""The fast kernels against the references of ``model/kernels.py`` (the specification)."""

import math

import numpy as np
import pytest

from predinav.bench.pruning import PruningGridScorer
from predinav.model import kernels
from predinav.model.fast_kernels import (
    FastGridScorer,
    FieldCache,
    KernelError,
    grid_activity_fast,
    grid_activity_pairs,
    place_cell_activity_fast,
    self_similarity_fast,
)
from predinav.model.params import ParameterError

ALPHA_P = 0.4


def _module(size=11, spacing=0.3):
    half = size // 2
    ii, jj = np.meshgrid(np.arange(size) - half, np.arange(size) - half, indexing="ij")
    return spacing * np.stack([ii.ravel(), jj.ravel()], axis=1).astype(float)


def _random_context(rng, n, n_types=3, extent=4.0):
    return rng.integers(0, n_types, n), rng.uniform(-extent, extent, (n, 2))


def _structured_pair(rng, n_stored=40, keep=30, turn_deg=25.0, shift=(0.45, -0.3), noise=0.02):
    """A stored context and a view of it from a moved, turned pose (noisy, some cues missing):
    the grid search must find the movement back."""
    pt, pxy = _random_context(rng, n_stored, 4, 4.0)
    pick = rng.permutation(n_stored)[:keep]
    a = math.radians(turn_deg)
    rot = np.array([[math.cos(a), math.sin(a)], [-math.sin(a), math.cos(a)]])  # R(-a)
    oxy = (pxy[pick] - np.asarray(shift)) @ rot.T + rng.normal(0.0, noise, (keep, 2))
    return pt, pxy, pt[pick], oxy


def _loop_pair():
    """Two views of the bundled 'loop' through the simulator: one stored (place frame), one 10
    steps later (egocentric)."""
    from predinav.sim import Simulation, load_scenario

    sim = Simulation(load_scenario("loop"), seed=3)
    follower = sim.route_follower()
    views = []
    for _ in range(40):
        views.append((sim.observe().context, sim.true_pose.heading))
        sim.apply(follower.next_command(sim.true_pose))
    stored, heading = views[20]
    return stored.rotated(heading), views[30][0]


# --- exact kernels ---------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_place_cell_activity_fast_equals_reference(seed):
    rng = np.random.default_rng(seed)
    ot, oxy = _random_context(rng, int(rng.integers(1, 60)), 5, 5.0)
    pt, pxy = _random_context(rng, int(rng.integers(1, 60)), 5, 5.0)
    if seed == 0:  # cues at the origin and at exactly alpha from each other
        oxy[0] = 0.0
        pxy[0] = (1.5, 0.0)
    headings = rng.uniform(-4, 8, 37)
    ref = kernels.place_cell_activity_reference(ot, oxy, pt, pxy, headings, 1.5)
    fast = place_cell_activity_fast(ot, oxy, pt, pxy, headings, 1.5)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)


def test_self_similarity_counts_each_cue_once_and_neighbours():
    # two same-type cues 0.75 apart: 1 + 1 + 2 * f1(0.75) = 2 + 2 * 0.5 = 3
    assert self_similarity_fast(np.array([0, 0]), np.array([[0.0, 0], [0.75, 0]]), 1.5) == (
        pytest.approx(3.0, abs=1e-12)
    )
    # of different types they subtract: 2 - 1 = 1
    assert self_similarity_fast(np.array([0, 1]), np.array([[0.0, 0], [0.75, 0]]), 1.5) == (
        pytest.approx(1.0, abs=1e-12)
    )


@pytest.mark.parametrize("seed", range(3))
def test_grid_activity_fast_equals_reference(seed):
    rng = np.random.default_rng(10 + seed)
    ot, oxy = _random_context(rng, 25)
    pt, pxy = _random_context(rng, 35)
    headings = np.deg2rad(np.arange(0.0, 360.0, 15.0))
    offsets = _module(7)
    ref = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P)
    np.testing.assert_allclose(
        grid_activity_fast(ot, oxy, pt, pxy, headings, offsets, ALPHA_P), ref, atol=1e-9, rtol=0
    )
    hh = rng.integers(0, headings.size, 50)
    gg = rng.integers(0, offsets.shape[0], 50)
    np.testing.assert_allclose(
        grid_activity_pairs(ot, oxy, pt, pxy, headings, offsets, hh, gg, ALPHA_P),
        ref[hh, gg],
        atol=1e-9,
        rtol=0,
    )


def test_exact_search_of_close_offsets_equals_reference():
    # a refinement: headings 0.25 degree apart, offsets 0.05 BU apart (the grouped exact path)
    rng = np.random.default_rng(5)
    pt, pxy, ot, oxy = _structured_pair(rng)
    headings = math.radians(-25.0) + np.deg2rad(np.arange(-1.0, 1.01, 0.25))
    xs = np.arange(-0.15, 0.151, 0.05)
    gx, gy = np.meshgrid(xs, xs, indexing="ij")
    offsets = np.array([0.45, -0.3]) + np.stack([gx.ravel(), gy.ravel()], axis=1)
    scorer = FastGridScorer(pt, pxy, ALPHA_P)
    ref = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P)
    np.testing.assert_allclose(scorer(ot, oxy, headings, offsets), ref, atol=1e-9, rtol=0)


@pytest.mark.parametrize("radius", [1, 2])
@pytest.mark.parametrize("nearest", [False, True])
def test_exact_search_of_a_tracking_window_equals_reference(radius, nearest):
    # a tracking window: 25 headings 1 degree apart and the 3 x 3 or 5 x 5 grid cells around the
    # prediction (the grouped exact path, whose cues are gathered once over the headings' arc);
    # cues up to 12 BU away sweep arcs longer than a bucket, some land beyond every stored cue
    rng = np.random.default_rng(11)
    pt, pxy = _random_context(rng, 400, 3, 8.0)
    ot = np.concatenate([pt[:150], rng.integers(0, 4, 30)])  # type 3 is never stored
    oxy = np.concatenate([pxy[:150] + rng.normal(0.0, 0.1, (150, 2)),
                          rng.uniform(-12.0, 12.0, (30, 2))])  # fmt: skip
    headings = math.radians(40.0) + np.deg2rad(np.arange(-12.0, 12.5, 1.0))
    cells = _module()
    offsets = cells[np.max(np.abs(cells), axis=1) <= 0.3 * radius + 1e-9] + [0.2, -0.1]
    scorer = FastGridScorer(pt, pxy, ALPHA_P, nearest=nearest, nearest_exact_max_entries=10**9)
    assert 0.5 * math.hypot(*np.ptp(offsets, axis=0)) <= scorer.group_spread
    ref = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P,
                                          "nearest" if nearest else "sum")  # fmt: skip
    got = scorer(ot, oxy, headings, offsets)
    assert ref.max() > 1.0  # the stored cues are reached
    np.testing.assert_allclose(got, ref, atol=1e-9, rtol=0)


# --- score fields ----------------------------------------------------------------------------


def _check_field_scorer(pt, pxy, ot, oxy, headings, offsets, resolution=0.02):
    ref = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P)
    scorer = FastGridScorer(pt, pxy, ALPHA_P, resolution=resolution, cache=FieldCache(2),
                            exact_max_entries=0)  # fmt: skip
    field, bound = scorer.field_scores(ot, oxy, headings, offsets)
    # the stated, derived bound holds at every entry (float32 fields: 1e-4 of slack)
    assert np.all(np.abs(field - ref) <= bound + 1e-4)
    # and it is tight enough to be useful: at most r / (sqrt(2) alpha') per overlapping pair
    pairs_bound = resolution / (math.sqrt(2) * ALPHA_P) * len(ot) * len(pt)
    assert bound.max() <= pairs_bound
    got = scorer(ot, oxy, headings, offsets)
    assert np.all(np.abs(got - ref) <= scorer.last_bound + 1e-4)
    best = np.unravel_index(np.argmax(got), got.shape)
    # the argmax is the reference's (or ties with it), and is scored exactly there
    assert ref[best] >= ref.max() - 1e-9
    assert got[best] == pytest.approx(ref.max(), abs=1e-9)
    return ref, got


@pytest.mark.parametrize("seed", range(3))
def test_field_scorer_structured_finds_the_movement(seed):
    rng = np.random.default_rng(20 + seed)
    pt, pxy, ot, oxy = _structured_pair(rng)
    headings = np.deg2rad(np.arange(0.0, 360.0, 5.0))
    offsets = _module()
    ref, got = _check_field_scorer(pt, pxy, ot, oxy, headings, offsets)
    h, g = np.unravel_index(np.argmax(got), got.shape)
    # the view was taken from (0.45, -0.3), turned 25 degrees: R(25) p + m brings it back
    assert np.rad2deg(headings[h]) == pytest.approx(25.0, abs=5.0)
    np.testing.assert_allclose(offsets[g], [0.45, -0.3], atol=0.16)


@pytest.mark.parametrize("seed", range(2))
def test_field_scorer_random_contexts(seed):
    rng = np.random.default_rng(30 + seed)
    ot, oxy = _random_context(rng, 30)
    pt, pxy = _random_context(rng, 40)
    _check_field_scorer(pt, pxy, ot, oxy, np.deg2rad(np.arange(0.0, 360.0, 7.5)), _module())


def test_field_scorer_on_simulated_loop_views():
    stored, observed = _loop_pair()
    headings = np.deg2rad(np.arange(0.0, 360.0, 4.0))
    _check_field_scorer(stored.types, stored.xy, observed.types, observed.xy, headings, _module())


def test_general_offsets_agree_with_the_lattice_path():
    rng = np.random.default_rng(7)
    pt, pxy, ot, oxy = _structured_pair(rng)
    headings = np.deg2rad(np.arange(0.0, 360.0, 10.0))
    offsets = _module()
    scorer = FastGridScorer(pt, pxy, ALPHA_P, cache=FieldCache(2), exact_max_entries=0)
    lattice, b1 = scorer.field_scores(ot, oxy, headings, offsets)
    shuffled = np.random.default_rng(1).permutation(offsets.shape[0])
    # a permuted lattice is still a lattice; a shift by 1e-4 BU is not (the general path)
    lat2, _ = scorer.field_scores(ot, oxy, headings, offsets[shuffled])
    np.testing.assert_allclose(lat2, lattice[:, shuffled], atol=1e-5)
    general, b2 = scorer.field_scores(ot, oxy, headings, offsets + 1e-4)
    ref = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets + 1e-4, ALPHA_P)
    assert np.all(np.abs(general - ref) <= b2 + 1e-4)


def test_scorer_without_common_types_scores_zero():
    scorer = FastGridScorer(np.array([0, 0]), np.array([[1.0, 0.0], [0.0, 1.0]]), ALPHA_P)
    out = scorer(np.array([1, 2]), np.array([[1.0, 0.0], [0.0, 1.0]]), np.zeros(3), _module())
    assert out.shape == (3, 121) and not np.any(out)
    assert scorer(np.zeros(0, int), np.zeros((0, 2)), np.zeros(3), _module()).shape == (3, 121)


def test_field_cache_is_bounded_and_reused():
    rng = np.random.default_rng(2)
    cache = FieldCache(2)
    headings = np.deg2rad(np.arange(0.0, 360.0, 30.0))
    scorers = [
        FastGridScorer(*_random_context(rng, 20), ALPHA_P, cache=cache, exact_max_entries=0)
        for _ in range(3)
    ]
    ot, oxy = _random_context(rng, 10)
    for s in scorers:
        s(ot, oxy, headings, _module())
    assert len(cache) == 2 and cache.misses == 3
    hits = cache.hits
    scorers[2](ot, oxy, headings, _module())
    assert cache.hits > hits and cache.misses == 3
    scorers[0](ot, oxy, headings, _module())  # evicted: built again
    assert cache.misses == 4


def test_factory_and_errors():
    t, xy = np.array([0, 1]), np.array([[0.0, 0.0], [1.0, 1.0]])
    fast = kernels.make_grid_scorer("fast", t, xy, ALPHA_P)
    assert isinstance(fast, FastGridScorer) and not fast.nearest
    assert isinstance(kernels.make_grid_scorer("reference", t, xy, ALPHA_P),
                      kernels.ReferenceGridScorer)  # fmt: skip
    assert isinstance(kernels.make_grid_scorer("numpy", t, xy, ALPHA_P), kernels.NumpyGridScorer)
    # the pairing and the field resolution reach the fast scorer
    near = kernels.make_grid_scorer("fast", t, xy, ALPHA_P, "nearest", 0.05)
    assert near.nearest and near.nearest_resolution == 0.05
    # each scorer of the factory has its own field-cache key
    assert kernels.make_grid_scorer("fast", t, xy, ALPHA_P).key != fast.key
    with pytest.raises(ParameterError, match="kernel"):
        kernels.make_grid_scorer("magic", t, xy, ALPHA_P)
    with pytest.raises(KernelError, match="resolution"):
        FastGridScorer(t, xy, ALPHA_P, resolution=1.0)
    with pytest.raises(KernelError, match="must match"):
        FastGridScorer(t, xy[:1], ALPHA_P)
    with pytest.raises(KernelError, match="max_entries"):
        FieldCache(0)


@pytest.mark.parametrize("source", ["structured", "loop"])
def test_branch_and_bound_keeps_the_argmax_and_bounds_every_entry(source):
    if source == "loop":
        stored, observed = _loop_pair()
        pt, pxy, ot, oxy = stored.types, stored.xy, observed.types, observed.xy
    else:
        pt, pxy, ot, oxy = _structured_pair(np.random.default_rng(40))
    headings = np.deg2rad(np.arange(0.0, 360.0, 2.0))
    offsets = _module()
    ref = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P)
    scorer = PruningGridScorer(pt, pxy, ALPHA_P, cache=FieldCache(2))
    got = scorer(ot, oxy, headings, offsets)
    assert 0 < scorer.last_evaluated_blocks < math.ceil(headings.size / scorer.block)
    best = np.unravel_index(np.argmax(got), got.shape)
    assert ref[best] >= ref.max() - 1e-9
    assert got[best] == pytest.approx(ref.max(), abs=1e-9)
    assert np.all(np.abs(got - ref) <= scorer.last_bound + 1e-4)


def test_pruning_scorer_is_the_fast_scorer_where_it_does_not_prune():
    # small searches, non-lattice offsets and the nearest pairing go through FastGridScorer
    rng = np.random.default_rng(41)
    pt, pxy = _random_context(rng, 40)
    ot, oxy = _random_context(rng, 25)
    headings = np.deg2rad(np.arange(0.0, 360.0, 3.0))
    scattered = rng.uniform(-1.5, 1.5, (121, 2))
    for offsets, hh in ((_module(), headings[:10]), (scattered, headings)):
        plain = FastGridScorer(pt, pxy, ALPHA_P, cache=FieldCache(2))(ot, oxy, hh, offsets)
        pruned = PruningGridScorer(pt, pxy, ALPHA_P, cache=FieldCache(2))(ot, oxy, hh, offsets)
        assert np.array_equal(plain, pruned)
    plain = FastGridScorer(pt, pxy, ALPHA_P, nearest=True)(ot, oxy, headings, _module())
    pruned = PruningGridScorer(pt, pxy, ALPHA_P, nearest=True)(ot, oxy, headings, _module())
    assert np.array_equal(plain, pruned)
    with pytest.raises(KernelError, match="block"):
        PruningGridScorer(pt, pxy, ALPHA_P, block=1)
    with pytest.raises(KernelError, match="sub_block"):
        PruningGridScorer(pt, pxy, ALPHA_P, block=4, sub_block=5)


# --- the context update's merge test ----------------------------------------------------------


def _merge_case(rng, n, m, n_types=3):
    """Cues (some exactly on stored ones, some equidistant from two) and stored cues."""
    st, sxy = _random_context(rng, m, n_types, 2.0)
    ot, oxy = _random_context(rng, n, n_types, 2.0)
    if m and n >= 4:
        oxy[0], ot[0] = sxy[0], st[0]  # on a stored cue: distance 0
        oxy[1] = sxy[0] + (0.3, 0.0)
        ot[1] = st[0]
        sxy = np.concatenate([sxy, [sxy[0] + (0.6, 0.0)]])  # a tie for cue 1: the first wins
        st = np.concatenate([st, [st[0]]])
    return ot, oxy, st, sxy


@pytest.mark.parametrize("seed", range(6))
def test_nearest_same_type_is_the_reference_bit_for_bit(seed):
    from predinav.model.fast_kernels import nearest_same_type

    rng = np.random.default_rng(40 + seed)
    n, m = int(rng.integers(0, 40)), [0, 1, 5, 30, 60, 200][seed]
    ot, oxy, st, sxy = _merge_case(rng, n, m)
    ref_d2, ref_arg = kernels.nearest_same_type_reference(ot, oxy, st, sxy)
    d2, arg = nearest_same_type(ot, oxy, st, sxy)
    assert d2.tobytes() == ref_d2.tobytes()
    assert np.array_equal(arg, ref_arg)


def test_nearest_same_type_of_a_type_never_stored_is_infinite():
    from predinav.model.fast_kernels import nearest_same_type

    d2, arg = nearest_same_type(np.array([0, 2]), np.array([[0.0, 0.0], [1.0, 1.0]]),
                                np.array([0, 0]), np.array([[3.0, 4.0], [0.0, 1.0]]))  # fmt: skip
    assert d2.tolist() == [1.0, math.inf]
    assert arg.tolist() == [1, 0]


@pytest.mark.parametrize("room", [-3, 0, 1, 4, 1000])
@pytest.mark.parametrize("seed", range(3))
def test_distinct_cues_is_the_reference(seed, room):
    from predinav.model.fast_kernels import distinct_cues

    rng = np.random.default_rng(60 + seed)
    # clustered cues, so that many are within the merge radius of an earlier one
    types = rng.integers(0, 2, 80)
    xy = rng.integers(0, 6, (80, 2)) * 0.25 + rng.normal(0.0, 0.05, (80, 2))
    candidates = np.flatnonzero(rng.random(80) < 0.7)
    ref = kernels.distinct_cues_reference(types, xy, candidates, room, 0.3**2)
    got = distinct_cues(types, xy, candidates, room, 0.3**2)
    assert got.tolist() == ref.tolist()
    assert len(got) <= max(room, 0)


def test_close_offsets_are_centred_as_numpy_would():
    from predinav.model.fast_kernels import _centred

    rng = np.random.default_rng(7)
    for offsets in (rng.uniform(-3, 3, (25, 2)), rng.normal(0, 1e-3, (121, 2)) + 1e5,
                    np.array([[0.1, -0.2]])):  # fmt: skip
        lo, hi = offsets.min(axis=0), offsets.max(axis=0)
        centre = 0.5 * (lo + hi)
        gx, gy, cx, cy, spread = _centred(offsets)
        assert (cx, cy) == (centre[0], centre[1])
        assert gx.tobytes() == (offsets[:, 0] - centre[0]).tobytes()
        assert gy.tobytes() == (offsets[:, 1] - centre[1]).tobytes()
        assert spread == pytest.approx(0.5 * float(np.hypot(*(hi - lo))), rel=1e-15)


def test_cue_buckets_hold_each_stored_cue_once_in_its_bucket_in_order():
    # brute force: each type's cues, bucket by bucket (row-major from the type's lowest x and
    # y, side alpha'), in their sorted order within a bucket; a lattice puts cues on edges
    from predinav.model.fast_kernels import _Buckets, _SortedCues

    rng = np.random.default_rng(8)
    types = rng.integers(0, 4, 300)
    xy = np.round(rng.normal(0.0, 3.0, (300, 2)) * 5.0) / 5.0
    cues = _SortedCues(types, xy)
    b = _Buckets(cues, ALPHA_P)
    for t, (s, e) in enumerate(zip(cues.t_start, cues.t_end, strict=True)):
        x, y = cues.x[s:e], cues.y[s:e]
        assert (b.bx0[t], b.by0[t]) == (x.min(), y.min())
        nx, ny = b.bnx[t], b.bny[t]
        col = np.minimum(np.floor((x - x.min()) / ALPHA_P).astype(int), nx - 1)
        row = np.minimum(np.floor((y - y.min()) / ALPHA_P).astype(int), ny - 1)
        assert col.max() == nx - 1 and row.max() == ny - 1
        for r in range(ny):
            for c in range(nx):
                cell = b.boff[t] + r * nx + c
                got = slice(b.cstart[cell], b.cstart[cell + 1])
                want = (row == r) & (col == c)
                assert b.sx[got].tolist() == x[want].tolist()
                assert b.sy[got].tolist() == y[want].tolist()
    assert b.cstart[-1] == len(types) and b.cstart[0] == 0
