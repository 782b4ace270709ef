"""The compiled building blocks that the speed-ups of issue 5 touched, held to brute force:
the polar field of the recognizer's candidate stages (runs that wrap around 0 degrees), its
max-pooled form, the search for a place's cues within reach, and the two-level branch and bound
over head directions of the fast grid scorer."""

import math

import numpy as np
import pytest

from predinav.bench.pruning import PruningGridScorer
from predinav.model import kernels
from predinav.model.fast_kernels import FieldCache
from predinav.model.recognition import _polar_sums, _pooled_field, _reach_end

ALPHA = 1.5


def _brute_polar(ot, orho, oth, chan, n_q, dr, n_b, pad):
    """S[b, q, a] = sum of f1 over the observed cues (of channel q; n_q: all) at the polar node
    (b dr, a degrees), straight from the definition."""
    out = np.zeros((n_b + 1, n_q + 1, 360 + pad))
    a = np.radians(np.arange(360))
    for b in range(n_b):
        nx, ny = b * dr * np.cos(a), b * dr * np.sin(a)
        for i in range(ot.shape[0]):
            d = np.hypot(nx - orho[i] * math.cos(oth[i]), ny - orho[i] * math.sin(oth[i]))
            v = np.where(d < ALPHA, 1.0 - d / ALPHA, 0.0)
            out[b, n_q, :360] += v
            if chan[ot[i]] < n_q:
                out[b, chan[ot[i]], :360] += v
    out[:n_b, :, 360:] = out[:n_b, :, :pad]
    return out


@pytest.mark.parametrize("seed", range(3))
def test_polar_sums_equal_the_definition_also_across_zero_degrees(seed):
    rng = np.random.default_rng(seed)
    n = 12
    orho = rng.uniform(0.0, 6.0, n)
    oth = rng.uniform(-math.pi, math.pi, n)
    oth[:3] = [0.0, -0.01, math.radians(359.5) - 2 * math.pi]  # runs that wrap around 0
    ot = rng.integers(0, 3, n)
    chan = np.array([0, 1, 2, 2, 2, 2, 2, 2], np.int64)  # types 0 and 1 present: n_q = 2
    n_q, dr, pad = 2, 0.25, 6
    n_b = int(math.ceil((orho.max() + ALPHA) / dr)) + 1
    buf = np.full((n_b + 1) * (n_q + 1) * (360 + pad), 7.0, np.float32)  # stale data: zeroed
    got = _polar_sums(ot, orho, oth, chan, n_q, ALPHA, dr, n_b, pad, buf)
    want = _brute_polar(ot, orho, oth, chan, n_q, dr, n_b, pad)
    np.testing.assert_allclose(got, want, atol=2e-5)


def test_pooled_field_is_the_best_over_each_sub_window():
    rng = np.random.default_rng(4)
    n_b, n_q, s = 5, 2, 6
    n_v = -(-360 // s) + 8
    S = rng.uniform(0.0, 3.0, (n_b + 1, n_q + 1, 360 + s)).astype(np.float32)
    S[2, 1] = 0.0  # a channel without cues in this ring copies the absent channel's field
    S[-1] = 0.0
    S[:, :, 360:] = S[:, :, :s]
    P = _pooled_field(S, s, n_v)
    for b in range(n_b + 1):
        for q in range(n_q + 1):
            g = 2.0 * S[b, q, :360] - S[b, n_q, :360] if q < n_q else -S[b, n_q, :360]
            g = np.concatenate([g, g])
            for r in range(s):
                for v in range(n_v):
                    a = (r + s * v) % 360
                    assert P[b, q, r, v] == pytest.approx(float(g[a : a + s].max()), abs=1e-5)


def test_reach_end_is_the_first_cue_out_of_reach():
    rng = np.random.default_rng(5)
    for _ in range(200):
        n = int(rng.integers(0, 30))
        cbt = np.sort(rng.integers(0, 400, n)).astype(np.uint16)
        zero = int(rng.integers(0, 420))
        a = int(rng.integers(0, n + 1))
        b = int(rng.integers(a, n + 1))
        want = a + int(np.searchsorted(cbt[a:b], zero, side="left"))
        assert _reach_end(cbt, a, b, zero) == want


def _views():
    from predinav.sim import Simulation, load_scenario

    sim = Simulation(load_scenario("loop"), seed=11)
    follower = sim.route_follower()
    views = []
    for _ in range(60):
        views.append((sim.observe().context, sim.true_pose.heading))
        sim.apply(follower.next_command(sim.true_pose))
    stored, heading = views[30]
    return stored.rotated(heading), views[42][0]


@pytest.mark.parametrize("sub_block", [1, 2, 4, 8])
def test_two_level_branch_and_bound_keeps_the_exact_argmax(sub_block):
    # 360 x 121, as the bench: whatever the sub-block, the maximum is the reference's, scored
    # exactly, every entry is within its stated bound, and sub-blocks evaluate fewer headings
    stored, observed = _views()
    headings = np.deg2rad(np.arange(360.0))
    ii, jj = np.meshgrid(np.arange(11) - 5, np.arange(11) - 5, indexing="ij")
    offsets = 0.3 * np.stack([ii.ravel(), jj.ravel()], axis=1).astype(float)
    ref = kernels.grid_activity_reference(
        observed.types, observed.xy, stored.types, stored.xy, headings, offsets, 0.4
    )
    scorer = PruningGridScorer(stored.types, stored.xy, 0.4, cache=FieldCache(2),
                               sub_block=sub_block)  # fmt: skip
    got = scorer(observed.types, observed.xy, headings, offsets)
    best = np.unravel_index(np.argmax(got), got.shape)
    assert ref[best] >= ref.max() - 1e-9
    assert got[best] == pytest.approx(ref.max(), abs=1e-9)
    assert np.all(np.abs(got - ref) <= scorer.last_bound + 1e-4)
    assert 0 < scorer.last_evaluated_headings <= scorer.block * scorer.last_evaluated_blocks
    if sub_block < scorer.block:
        one_level = PruningGridScorer(stored.types, stored.xy, 0.4, cache=FieldCache(2),
                                      sub_block=scorer.block)  # fmt: skip
        one_level(observed.types, observed.xy, headings, offsets)
        assert scorer.last_evaluated_headings <= one_level.last_evaluated_headings
