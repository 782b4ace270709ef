"""The executors behind --jobs and sweeps: results in the items' order, errors handed back."""

from __future__ import annotations

import math

import pytest

from predinav.parallel import InlineExecutor, ProcessExecutor


@pytest.mark.parametrize("make", [InlineExecutor, lambda: ProcessExecutor(2)])
def test_map_keeps_the_order_and_as_completed_hands_back_errors(make) -> None:
    items = [16.0, 1.0, 81.0, 4.0]
    seen = []
    with make() as ex:
        assert ex.map(math.sqrt, items, on_done=lambda i, v: seen.append((i, v))) == [
            4.0,
            1.0,
            9.0,
            2.0,
        ]
        assert sorted(seen) == [(0, 4.0), (1, 1.0), (2, 9.0), (3, 2.0)]
        outcomes = sorted(ex.as_completed(math.sqrt, [4.0, -1.0]), key=lambda o: o.index)
        assert outcomes[0].result() == 2.0
        assert isinstance(outcomes[1].error, ValueError)
        with pytest.raises(ValueError, match="math domain error"):
            ex.map(math.sqrt, [1.0, -1.0])
