"""The step's fast paths give the same bits as the numpy forms they replace (issue 5)."""

import math

import numpy as np
import pytest

from predinav.context import Context
from predinav.model.grid_module import GridModule
from predinav.model.head_direction import wrap_angle
from predinav.model.navigator import _transformed_xy
from predinav.model.params import GridModuleParams


@pytest.mark.parametrize(
    "params",
    [GridModuleParams(), GridModuleParams(orientation_deg=17.0, spacing=0.37)],
    ids=["default", "rotated"],
)
def test_nearest_cell_matches_the_solve(params: GridModuleParams) -> None:
    module = GridModule(params)
    rng = np.random.default_rng(3)
    ties = rng.integers(-40, 40, (2000, 2)) + np.array([0.5, 0.0])
    points = np.concatenate(
        [
            rng.uniform(-30, 30, (4000, 2)),
            rng.uniform(-1e9, 1e9, (200, 2)),
            module.cells_to_offsets(ties),  # exact half-integer coordinates: ties
            module.cells_to_offsets(ties) + rng.normal(0, 1e-11, (2000, 2)),
        ]
    )
    for q in points:
        expected = np.round(np.linalg.solve(module._basis, q)).astype(int)
        got = module.nearest_cell(q)
        assert got.dtype == expected.dtype
        np.testing.assert_array_equal(got, expected)


def test_wrap_angle_scalar_is_bit_identical_to_numpy() -> None:
    rng = np.random.default_rng(4)
    values = np.concatenate(
        [
            rng.uniform(-40, 40, 5000),
            np.arange(-20, 21) * np.pi,
            np.arange(-20, 21) * np.pi + 4e-16,
            [0.0, -0.0, 1e300, -1e300, 5e-324],
        ]
    )
    for v in values:
        expected = float(np.pi - np.mod(np.pi - np.float64(v), 2.0 * np.pi))
        for x in (float(v), np.float64(v)):
            got = wrap_angle(x)
            assert type(got) is float
            assert math.copysign(1.0, got) == math.copysign(1.0, expected)
            assert got == expected
    np.testing.assert_array_equal(wrap_angle(values), np.pi - np.mod(np.pi - values, 2 * np.pi))


def test_transformed_xy_is_the_context_transform() -> None:
    rng = np.random.default_rng(5)
    ctx = Context(rng.integers(0, 4, 50), rng.uniform(-5, 5, (50, 2)))
    near = np.hypot(ctx.xy[:, 0], ctx.xy[:, 1]) <= 4.0
    for angle, offset in [(0.3, (1.0, -2.0)), (-2.9, (0.0, 0.0)), (np.float64(1e-3), (7.5, 3.25))]:
        expected = ctx.subset(near).transformed(angle, offset).xy
        got = _transformed_xy(ctx.xy[near], angle, np.asarray(offset))
        assert got.tobytes() == expected.tobytes()


@pytest.mark.parametrize(
    "select",
    [
        lambda n: np.arange(n) % 3 == 0,
        lambda n: np.array([4, 0, 4, n - 1]),
        lambda n: slice(2, n, 5),
        lambda n: np.zeros(n, bool),
    ],
    ids=["mask", "index", "slice", "none"],
)
def test_a_subset_is_the_validated_context_of_the_same_cues(select) -> None:
    rng = np.random.default_rng(8)
    ctx = Context(rng.integers(0, 7, 30), rng.uniform(-5, 5, (30, 2)))
    sel = select(30)
    sub = ctx.subset(sel)
    built = Context(ctx.types[sel], ctx.xy[sel])
    for got, expected in ((sub.types, built.types), (sub.xy, built.xy)):
        assert got.dtype == expected.dtype and got.shape == expected.shape
        assert got.tobytes() == expected.tobytes()
        assert got.flags.c_contiguous and not got.flags.writeable


def test_a_subset_by_one_index_is_refused() -> None:
    from predinav.errors import ContextError

    ctx = Context(np.array([0, 1]), np.zeros((2, 2)))
    with pytest.raises(ContextError, match="1-D mask or index"):
        ctx.subset(np.int64(1))
