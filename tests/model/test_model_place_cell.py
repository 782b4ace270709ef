"""Place cells (Sec. 4.3, Eq. 1 and 4): normalisation, rotation invariance, context update."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from model_synth import observe, scattered_cues

from predinav.context import Context
from predinav.model.head_direction import HeadDirectionCells
from predinav.model.params import PlaceCellParams
from predinav.model.place_cell import PlaceCell

ALL = HeadDirectionCells().angles


def _wall_context() -> Context:
    # a green wall ahead with a red marker and two corners: a small block-world-like view
    xs = np.arange(-3, 4, dtype=float)
    types = [0] * xs.size + [1, 4, 5]
    xy = np.concatenate(
        [np.stack([np.full(xs.size, 3.0), xs], 1), [[3.0, 0.5], [3, 3.5], [3, -3.5]]]
    )
    return Context(np.array(types), xy)


def test_identical_context_gives_exactly_one():
    ctx = _wall_context()
    pc = PlaceCell(0, ctx.types, ctx.xy)
    assert pc.activities(ctx, np.zeros(1))[0] == 1.0
    act, heading = pc.activity(ctx, ALL)
    assert act == 1.0 and heading == 0.0


def test_type_shuffled_context_is_less_active():
    ctx = _wall_context()
    pc = PlaceCell(0, ctx.types, ctx.xy)
    shuffled = Context(np.roll(ctx.types, 3), ctx.xy)
    assert not np.array_equal(shuffled.types, ctx.types)
    act, _ = pc.activity(shuffled, ALL)
    assert act < 0.9


def test_dissimilar_context_is_negative():
    ctx = _wall_context()
    pc = PlaceCell(0, ctx.types, ctx.xy)
    other = Context(np.full(len(ctx), 2), ctx.xy)  # same places, every type different
    assert pc.activities(other, np.zeros(1))[0] < 0
    # Eq. 1 takes the best rotation: turned away, nothing overlaps, so the maximum is about 0
    assert pc.activity(other, ALL)[0] < 0.05


def test_activity_is_invariant_to_rotating_the_observed_context():
    rng = np.random.default_rng(0)
    types, xy = scattered_cues(rng, n=120, n_types=2)
    stored = observe(types, xy, (0.0, 0.0, 0.3))
    pc = PlaceCell(0, stored.types, stored.xy)
    seen = observe(types, xy, (0.4, -0.2, 0.5), rng, 0.5, 0.01)
    base, _ = pc.activity(seen, ALL)
    assert base > 0.2
    for deg in (1, 37, 90, 181, 359):
        # rotating by a whole number of head direction cells permutes the cells: same maximum
        rotated = seen.rotated(np.deg2rad(deg))
        assert abs(pc.activity(rotated, ALL)[0] - base) < 1e-9


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["max_self", "geometric"]))
def test_activity_stays_in_minus_one_one(seed, norm):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(1, 30, 2)
    a = Context(rng.integers(0, 7, n), rng.uniform(-2, 2, (n, 2)))
    b = Context(rng.integers(0, 7, m), rng.uniform(-2, 2, (m, 2)))
    pc = PlaceCell(0, b.types, b.xy, PlaceCellParams(normalisation=norm))
    acts = pc.activities(a, ALL[::10])
    assert np.all(acts >= -1.0) and np.all(acts <= 1.0)


def test_empty_contexts_have_zero_activity():
    ctx = _wall_context()
    pc = PlaceCell(0, ctx.types, ctx.xy)
    assert pc.activity(Context.empty(), ALL)[0] == 0.0


def test_context_update_merges_and_caps():
    ctx = _wall_context()
    pc = PlaceCell(0, ctx.types, ctx.xy, PlaceCellParams(merge_radius=0.3, max_cues=13))
    v0 = pc.version
    # a cue near a stored one of the same type is not added; one of another type is
    added = pc.add_cues(np.array([0, 2]), np.array([[3.1, 0.0], [3.1, 0.0]]))
    assert added == 1 and len(pc) == 11 and pc.version == v0 + 1
    # two new cues close to each other are added once; the cap stops the rest
    added = pc.add_cues(np.array([3, 3, 3, 6]), np.array([[0, 0], [0.05, 0], [5, 5], [6, 6.0]]))
    assert added == 2 and len(pc) == 13
    assert pc.add_cues(np.array([6]), np.array([[9.0, 9.0]])) == 0


def test_a_context_longer_than_max_cues_is_cut_with_a_warning():
    import pytest

    from predinav.errors import ContextTruncatedWarning

    ctx = _wall_context()
    n = len(ctx)
    with pytest.warns(ContextTruncatedWarning, match=f"{n} cues is stored as its first 5"):
        pc = PlaceCell(7, ctx.types, ctx.xy, PlaceCellParams(max_cues=5))
    assert len(pc) == 5
    np.testing.assert_array_equal(pc.xy, ctx.xy[:5])
