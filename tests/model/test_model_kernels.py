"""The kernels the model uses equal the plain references of Eq. 4 and Eq. 5."""

import numpy as np
import pytest

from predinav.model import kernels


def _contexts(seed: int, n: int = 30, m: int = 60):
    rng = np.random.default_rng(seed)
    return (
        rng.integers(0, 4, n),
        rng.uniform(-3, 3, (n, 2)),
        rng.integers(0, 4, m),
        rng.uniform(-3, 3, (m, 2)),
    )


def _lattice(radius: int, centre=(0, 0), spacing: float = 0.3) -> np.ndarray:
    d = np.arange(-radius, radius + 1)
    i, j = np.meshgrid(d + centre[0], d + centre[1], indexing="ij")
    return np.stack([i.ravel(), j.ravel()], axis=1) * spacing


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("window", ["full", "small", "shifted", "scattered"])
def test_grid_numpy_equals_reference(seed, window):
    ot, ox, pt, px = _contexts(seed)
    headings = np.deg2rad(np.arange(-30, 30, 3.0) + 10 * seed)
    offsets = {
        "full": _lattice(5),
        "small": _lattice(2, (1, -1)),
        "shifted": _lattice(2, (4, 5)),
        "scattered": np.random.default_rng(seed).uniform(-1.5, 1.5, (17, 2)),
    }[window]
    ref = kernels.grid_activity_reference(ot, ox, pt, px, headings, offsets, 0.4)
    fast = kernels.grid_activity_numpy(ot, ox, pt, px, headings, offsets, 0.4)
    assert ref.shape == fast.shape == (headings.size, offsets.shape[0])
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-9)
    assert ref.max() > 0  # the comparison is not between zeros


def test_grid_scorer_factory_kinds_agree():
    ot, ox, pt, px = _contexts(5)
    headings = np.deg2rad(np.arange(0, 360, 10.0))
    offsets = _lattice(5)
    ref = kernels.make_grid_scorer("reference", pt, px, 0.4)(ot, ox, headings, offsets)
    num = kernels.make_grid_scorer("numpy", pt, px, 0.4)(ot, ox, headings, offsets)
    np.testing.assert_allclose(num, ref, atol=1e-9)


def test_unknown_kernel_kind_is_an_error():
    with pytest.raises(ValueError, match="unknown grid kernel"):
        kernels.make_grid_scorer("gpu", np.zeros(1), np.zeros((1, 2)), 0.4)


def test_grid_numpy_empty_and_disjoint_types():
    ot, ox, pt, px = _contexts(0)
    h = np.zeros(3)
    off = _lattice(1)
    assert np.all(kernels.grid_activity_numpy(ot[:0], ox[:0], pt, px, h, off, 0.4) == 0)
    # no type in common: nothing matches
    out = kernels.grid_activity_numpy(
        np.zeros(5, int), ox[:5], np.ones(5, int), px[:5], h, off, 0.4
    )
    assert np.all(out == 0)


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_place_activity_numpy_equals_reference(seed):
    ot, ox, pt, px = _contexts(seed)
    headings = np.deg2rad(np.arange(0, 360, 7.0))
    ref = kernels.place_cell_activity_reference(ot, ox, pt, px, headings, 1.5)
    fast = kernels.place_cell_activity_numpy(ot, ox, pt, px, headings, 1.5)
    np.testing.assert_allclose(fast, ref, atol=1e-9)
    assert np.any(ref != 0)


def test_grid_single_pair_analytic():
    # one cue seen at (1, 0) and stored at (1.1, 0.2): at heading 0 and offset m the distance is
    # |(1, 0) + m - (1.1, 0.2)|, so f2 = 1 - d / 0.4
    offsets = np.array([[0.0, 0.0], [0.1, 0.2], [0.4, 0.2]])
    out = kernels.grid_activity_numpy(
        np.array([0]), np.array([[1.0, 0.0]]), np.array([0]), np.array([[1.1, 0.2]]),
        np.zeros(1), offsets, 0.4,
    )  # fmt: skip
    d = np.hypot(*(np.array([1.0, 0.0]) + offsets - [1.1, 0.2]).T)
    np.testing.assert_allclose(out[0], np.maximum(0, 1 - d / 0.4))


def test_fast_scorer_through_the_factory_has_the_reference_argmax():
    ot, ox, pt, px = _contexts(7, n=40, m=80)
    headings = np.deg2rad(np.arange(-20, 21, 1.0))
    offsets = _lattice(5)
    ref = kernels.make_grid_scorer("reference", pt, px, 0.4)(ot, ox, headings, offsets)
    fast = kernels.make_grid_scorer("fast", pt, px, 0.4)(ot, ox, headings, offsets)
    assert np.argmax(fast) == np.argmax(ref)
    assert fast.max() == pytest.approx(ref.max(), abs=1e-9)
