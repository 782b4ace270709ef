"""Eq. 5 with nearest pairing (issue 7): analytic cases, a property, and the implementations
(reference, NumPy, compiled exact, score field) held to each other."""

from __future__ import annotations

import numpy as np
import pytest

from predinav.model import fast_kernels, kernels
from predinav.model.params import GridModuleParams, ParameterError

ALPHA_P = 0.4


def _random_case(seed: int, n_obs: int = 60, n_pc: int = 200, spread: float = 4.0):
    rng = np.random.default_rng(seed)
    pt = rng.integers(0, 3, n_pc)
    pxy = rng.uniform(-spread, spread, (n_pc, 2))
    ot = rng.integers(0, 3, n_obs)
    oxy = rng.uniform(-spread, spread, (n_obs, 2))
    headings = np.radians(np.arange(-6.0, 7.0, 2.0))
    offsets = rng.uniform(-0.6, 0.6, (25, 2))
    return ot, oxy, pt, pxy, headings, offsets


def test_one_observed_cue_scores_its_nearest_stored_cue_only() -> None:
    stored = np.array([[1.0, 0.0], [1.1, 0.0], [3.0, 0.0]])
    types = np.zeros(3, dtype=np.int8)
    obs = np.array([[1.0, 0.0]])
    offsets = np.array([[0.0, 0.0], [0.05, 0.0], [2.0, 0.0]])
    got = kernels.grid_activity_reference(
        np.zeros(1, np.int8), obs, types, stored, np.zeros(1), offsets, ALPHA_P, "nearest"
    )[0]
    # at (0, 0) the cue sits on the first stored cue: f2(0) = 1 (the sum would add f2(0.1))
    # at (0.05, 0) it is 0.05 from both neighbours: 1 - 0.05 / 0.4; at (2, 0) on the third
    assert got == pytest.approx([1.0, 1.0 - 0.05 / ALPHA_P, 1.0])
    total = kernels.grid_activity_reference(
        np.zeros(1, np.int8), obs, types, stored, np.zeros(1), offsets, ALPHA_P, "sum"
    )[0]
    assert total[0] == pytest.approx(1.0 + (1.0 - 0.1 / ALPHA_P))


def test_a_cue_of_another_type_is_no_partner() -> None:
    got = kernels.grid_activity_reference(
        np.array([1]), np.zeros((1, 2)), np.array([0]), np.zeros((1, 2)), np.zeros(1),
        np.zeros((1, 2)), ALPHA_P, "nearest",
    )  # fmt: skip
    assert got[0, 0] == 0.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_nearest_is_at_most_the_sum_and_equal_when_stored_cues_are_far_apart(seed) -> None:
    ot, oxy, pt, pxy, headings, offsets = _random_case(seed)
    near = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P, "nearest")
    total = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P, "sum")
    assert np.all(near <= total + 1e-12)
    # stored cues on a lattice 1 m apart (> 2 alpha'): an observed cue meets at most one
    g = np.arange(-4.0, 4.5, 1.0)
    lattice = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
    lt = np.zeros(lattice.shape[0], dtype=np.int64)
    near = kernels.grid_activity_reference(ot * 0, oxy, lt, lattice, headings, offsets, ALPHA_P,
                                           "nearest")
    total = kernels.grid_activity_reference(ot * 0, oxy, lt, lattice, headings, offsets, ALPHA_P)
    assert np.allclose(near, total, atol=1e-12)


@pytest.mark.parametrize("seed", [3, 4])
def test_numpy_and_compiled_exact_kernels_equal_the_reference(seed) -> None:
    ot, oxy, pt, pxy, headings, offsets = _random_case(seed)
    ref = kernels.make_grid_scorer("reference", pt, pxy, ALPHA_P, "nearest")(
        ot, oxy, headings, offsets
    )
    num = kernels.make_grid_scorer("numpy", pt, pxy, ALPHA_P, "nearest")(ot, oxy, headings, offsets)
    assert np.allclose(num, ref, atol=1e-9)
    # the compiled exact kernel, grouped (close offsets) and pairwise (offsets far apart)
    exact = fast_kernels.FastGridScorer(pt, pxy, ALPHA_P, nearest=True,
                                        nearest_exact_max_entries=10**9)
    assert np.allclose(exact(ot, oxy, headings, offsets), ref, atol=1e-9)
    spread = offsets * 8.0
    ref_far = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, spread, ALPHA_P,
                                              "nearest")
    assert np.allclose(exact(ot, oxy, headings, spread), ref_far, atol=1e-9)
    pairs = fast_kernels.grid_activity_fast(ot, oxy, pt, pxy, headings, spread, ALPHA_P,
                                            nearest=True)
    assert np.allclose(pairs, ref_far, atol=1e-9)


@pytest.mark.parametrize("resolution", [0.05, 0.1])
def test_score_field_is_within_its_stated_bound_of_the_reference(resolution) -> None:
    ot, oxy, pt, pxy, headings, offsets = _random_case(5, n_obs=80, n_pc=400)
    ref = kernels.grid_activity_reference(ot, oxy, pt, pxy, headings, offsets, ALPHA_P, "nearest")
    scorer = fast_kernels.FastGridScorer(pt, pxy, ALPHA_P, nearest=True,
                                         nearest_resolution=resolution)
    field = scorer(ot, oxy, headings, offsets)  # 7 x 25 entries > 64: the field path
    bound = scorer.last_bound
    assert bound.shape == ref.shape
    assert np.all(np.abs(field - ref) <= bound + 1e-6)
    # and the bound is not vacuous: per cue, a fraction of f2's range
    n = int(np.sum(np.isin(ot, pt)))
    assert bound.max() == pytest.approx(n * resolution / (np.sqrt(2.0) * ALPHA_P))
    assert bound.max() < 0.2 * n


def test_score_fields_are_not_the_sum_fields() -> None:
    scorer = fast_kernels.FastGridScorer(np.zeros(2), np.zeros((2, 2)), ALPHA_P, nearest=True)
    with pytest.raises(fast_kernels.KernelError, match="sum pairing"):
        scorer.field()


def test_pairing_is_validated() -> None:
    with pytest.raises(ParameterError, match="pairing"):
        GridModuleParams(pairing="all")
    with pytest.raises(ParameterError, match="pairing"):
        kernels.make_grid_scorer("reference", np.zeros(1), np.zeros((1, 2)), ALPHA_P, "max")
    with pytest.raises(ParameterError, match="field_resolution"):
        GridModuleParams(field_resolution=0.0)
