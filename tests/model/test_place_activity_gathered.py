"""The compiled pairs of Eq. 4 give ``kernels.place_cell_activity_numpy``'s values, bit for bit
(the place cells' activities and self-similarities go through them)."""

from __future__ import annotations

import numpy as np
import pytest

from predinav.context import Context
from predinav.model import kernels
from predinav.model.fast_kernels import place_cell_activity_gathered
from predinav.model.params import PlaceCellParams
from predinav.model.place_cell import PlaceCell


def _context(rng: np.random.Generator, n: int, spread: float = 20.0):
    return rng.integers(0, 4, n).astype(np.int8), rng.uniform(-spread, spread, (n, 2))


@pytest.mark.parametrize("seed", range(6))
def test_random_contexts_give_the_numpy_values(seed) -> None:
    rng = np.random.default_rng(seed)
    for _ in range(40):
        ot, ox = _context(rng, int(rng.integers(0, 300)))
        pt, px = _context(rng, int(rng.integers(0, 300)))
        headings = rng.uniform(-np.pi, np.pi, int(rng.choice([1, 13, 360])))
        alpha = float(rng.choice([0.3, 1.0, 1.5, 5.0]))
        want = kernels.place_cell_activity_numpy(ot, ox, pt, px, headings, alpha)
        got = place_cell_activity_gathered(ot, ox, pt, px, headings, alpha)
        np.testing.assert_array_equal(got, want)


def test_self_similarity_and_edge_cases_give_the_numpy_values() -> None:
    rng = np.random.default_rng(1)
    t, xy = _context(rng, 800)
    h0 = np.zeros(1)
    assert place_cell_activity_gathered(t, xy, t, xy, h0, 1.0)[0] == kernels.self_similarity(
        t, xy, 1.0)
    headings = np.linspace(-np.pi, np.pi, 360)
    cases = [
        (t[:0], xy[:0], t, xy),  # nothing seen
        (t, xy, t[:0], xy[:0]),  # nothing stored
        (t[:1], xy[:1], t[:1], xy[:1]),  # one cue each
        (t[:5], xy[:5] + 1000.0, t[:5], xy[:5]),  # no pair within alpha
        (t, xy, t, xy),  # many pairs: the headings in several chunks
    ]
    for ot, ox, pt, px in cases:
        want = kernels.place_cell_activity_numpy(ot, ox, pt, px, headings, 1.0)
        np.testing.assert_array_equal(
            place_cell_activity_gathered(ot, ox, pt, px, headings, 1.0), want)
    assert kernels.place_cell_activity_numpy(t, xy, t, xy, headings, 1.0).any()


def test_place_cell_activities_are_the_numpy_kernel_normalised() -> None:
    rng = np.random.default_rng(3)
    params = PlaceCellParams()
    for _ in range(20):
        pt, px = _context(rng, int(rng.integers(1, 200)), 8.0)
        ot, ox = _context(rng, int(rng.integers(1, 200)), 8.0)
        pc = PlaceCell(0, pt, px, params)
        headings = np.deg2rad(np.arange(-6.0, 7.0))
        a = params.alpha
        raw = kernels.place_cell_activity_numpy(ot, ox, pc.types, pc.xy, headings, a)
        s_obs, s_pc = kernels.self_similarity(ot, ox, a), kernels.self_similarity(
            pc.types, pc.xy, a)
        assert pc.self_similarity == s_pc
        assert pc.observed_similarity(Context(ot, ox)) == s_obs
        norm = max(s_obs, s_pc) if params.normalisation == "max_self" else float(
            np.sqrt(max(s_obs, 0.0) * max(s_pc, 0.0)))
        if norm > 0:
            np.testing.assert_array_equal(
                pc.activities(Context(ot, ox), headings), np.clip(raw / norm, -1.0, 1.0))


def test_the_gathered_chunks_are_the_references() -> None:
    # the matrix-vector products are bit for bit the reference's only over the same chunks
    from predinav.model import fast_kernels

    assert fast_kernels._GATHER_CHUNK_ELEMENTS == kernels._CHUNK_ELEMENTS
