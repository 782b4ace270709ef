"""World.segment_is_free tests all sample points at once; it must answer exactly as testing them
one by one with World.is_free (the scenario checker's contract), touching cases included."""

import numpy as np

from predinav.sim.world import World


def reference(world, x0, y0, x1, y1, radius, step=0.02):
    """The per-point loop: is_free at n + 1 evenly spaced points, the first blocked one."""
    length = float(np.hypot(x1 - x0, y1 - y0))
    n = max(1, int(np.ceil(length / step)))
    for k in range(n + 1):
        t = k / n
        x, y = x0 + t * (x1 - x0), y0 + t * (y1 - y0)
        if not world.is_free(x, y, radius):
            return False, (x, y)
    return True, None


def test_segment_is_free_matches_the_per_point_loop():
    rng = np.random.default_rng(3)
    checked = blocked = 0
    for _ in range(20):
        h, w = (int(v) for v in rng.integers(4, 12, size=2))
        grid = (rng.random((h, w)) < 0.25) * rng.integers(1, 5, size=(h, w))
        world = World(grid.astype(np.int8))
        for _ in range(60):
            radius = float(rng.choice([0.0, 0.2, 0.25, 0.45, 0.7]))
            if rng.random() < 0.5:  # grid-aligned: touching (distance exactly r) is common
                a = rng.integers(0, 2 * max(h, w), size=4) / 2.0 + radius * rng.choice([-1, 1])
                x0, y0, x1, y1 = (float(v) for v in a)
            else:
                x0, x1 = (float(v) for v in rng.uniform(-0.5, w + 0.5, size=2))
                y0, y1 = (float(v) for v in rng.uniform(-0.5, h + 0.5, size=2))
            got = world.segment_is_free(x0, y0, x1, y1, radius)
            assert got == reference(world, x0, y0, x1, y1, radius), (x0, y0, x1, y1, radius)
            checked += 1
            blocked += not got[0]
    assert checked == 1200 and 0.2 * checked < blocked < 0.95 * checked  # both answers occur


def test_touching_a_block_is_free_and_overlapping_is_not():
    world = World(np.array([[0, 0, 0], [0, 1, 0], [0, 0, 0]], dtype=np.int8))
    # a disc of radius 0.375 sliding along y = 0.625 touches the block's south face (y = 1)
    assert world.segment_is_free(0.5, 0.625, 2.5, 0.625, 0.375) == (True, None)
    ok, at = world.segment_is_free(0.5, 0.63, 2.5, 0.63, 0.375)
    assert not ok and at is not None and at[0] > 0.5 and at[1] == 0.63
    assert world.segment_is_free(0.5, 0.5, 2.5, 0.5, 0.0) == (True, None)
    assert world.segment_is_free(0.5, 1.5, 2.5, 1.5, 0.0)[0] is False
