"""Context validation: what the model is given is checked when it is built, with an error that
names the cue."""

import numpy as np
import pytest

from predinav.context import N_CUE_TYPES, Context, CueType
from predinav.errors import ContextError

XY = np.array([[1.0, 0.0], [0.0, 2.0]])


@pytest.mark.parametrize("dtype", [np.int8, np.int16, np.int64, np.uint8, np.float64])
def test_valid_types_of_any_integral_dtype_become_read_only_int8(dtype):
    c = Context(np.array([0, N_CUE_TYPES - 1], dtype), XY)
    assert c.types.dtype == np.int8 and c.types.tolist() == [0, int(CueType.HIT)]
    assert not c.types.flags.writeable and not c.xy.flags.writeable
    assert c.xy.dtype == np.float64 and c.xy.tolist() == XY.tolist()


@pytest.mark.parametrize(
    ("types", "bad"),
    [
        (np.array([0, 263]), "[263]"),  # would wrap to 7 (HIT) in int8
        (np.array([0, 263.0]), "[263]"),
        (np.array([-1, 2], np.int8), "[-1]"),
        (np.array([0, -128], np.int8), "[-128]"),
        (np.array([0, N_CUE_TYPES], np.uint8), f"[{N_CUE_TYPES}]"),
        (np.array([300, -200], np.int16), "[-200, 300]"),
    ],
)
def test_unknown_types_are_refused_by_name(types, bad):
    with pytest.raises(ContextError) as err:
        Context(types, XY)
    assert str(err.value).startswith(f"unknown cue type(s) {bad}: valid types are 0..7 (GREEN,")


@pytest.mark.parametrize("types", [np.array([0.5, 1.0]), np.array([np.nan, 1.0])])
def test_types_that_are_not_integers_are_refused(types):
    with pytest.raises(ContextError, match="must be integers"):
        Context(types, XY)


def test_shapes_and_positions_are_checked():
    with pytest.raises(ContextError, match="1-D"):
        Context(np.zeros((2, 1), np.int8), XY)
    with pytest.raises(ContextError, match="shape \\(N, 2\\)"):
        Context(np.zeros(2, np.int8), np.zeros((2, 3)))
    with pytest.raises(ContextError, match="3 cue types but 2 cue positions"):
        Context(np.zeros(3, np.int8), XY)
    with pytest.raises(ContextError, match=r"cue 1 has a non-finite position \[0.0, inf\]"):
        Context(np.zeros(2, np.int8), np.array([[1.0, 0.0], [0.0, np.inf]]))


def test_an_empty_context_is_valid():
    c = Context(np.zeros(0, np.int64), np.zeros(0))
    assert len(c) == 0 and c.xy.shape == (0, 2) and c.types.dtype == np.int8
