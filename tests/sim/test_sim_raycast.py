"""Ray casting is exact: analytic distances, hits on faces, diagonal blocks, fast = reference."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from predinav.context import CueType
from predinav.sim import World, cast_rays, cast_rays_reference, load_scenario

CASTERS = [cast_rays, cast_rays_reference]


def room(width: int, height: int) -> World:
    """A closed rectangular room: walls one block thick, interior [1, W-1] x [1, H-1]."""
    g = np.ones((height, width), np.int8)
    g[1:-1, 1:-1] = 0
    return World(g)


def open_world(cells: list[tuple[int, int]], size: int = 12, code: int = 1) -> World:
    g = np.zeros((size, size), np.int8)
    for c, r in cells:
        g[r, c] = code
    return World(g)


def analytic_room_distance(x, y, a, x0, x1, y0, y1):
    """Distance from (x, y) inside [x0, x1] x [y0, y1] to its boundary along angle a."""
    dx, dy = math.cos(a), math.sin(a)
    ts = []
    if dx > 1e-15:
        ts.append((x1 - x) / dx)
    if dx < -1e-15:
        ts.append((x0 - x) / dx)
    if dy > 1e-15:
        ts.append((y1 - y) / dy)
    if dy < -1e-15:
        ts.append((y0 - y) / dy)
    return min(ts)


@pytest.mark.parametrize("caster", CASTERS)
def test_rectangular_room_matches_analytic_distances(caster):
    w = room(9, 7)  # interior [1, 8] x [1, 6]
    rng = np.random.default_rng(3)
    angles = np.linspace(-math.pi, math.pi, 720, endpoint=False) + 1e-3
    for _ in range(20):
        x, y = rng.uniform(1.05, 7.95), rng.uniform(1.05, 5.95)
        scan = caster(w, x, y, 0.0, angles, 100.0)
        expected = np.array([analytic_room_distance(x, y, a, 1, 8, 1, 6) for a in angles])
        np.testing.assert_allclose(scan.ranges, expected, rtol=0, atol=1e-9)
        assert np.all(scan.colours == int(CueType.GREEN))


@pytest.mark.parametrize("caster", CASTERS)
def test_single_block_face_on(caster):
    w = open_world([(5, 5)])
    # from straight below the face's centre, 3 BU away, looking north
    scan = caster(w, 5.5, 2.0, math.pi / 2, np.array([0.0]), 50.0)
    assert scan.ranges[0] == pytest.approx(3.0, abs=1e-12)
    assert scan.colours[0] == int(CueType.GREEN)
    assert scan.face_ids[0] == (5 * 12 + 5) * 4 + 3  # south face of cell (5, 5)
    assert scan.face_u[0] == pytest.approx(0.5, abs=1e-12)
    np.testing.assert_allclose(scan.hit_xy[0], [5.5, 5.0], atol=1e-12)
    np.testing.assert_allclose(scan.normals[0], [0.0, -1.0])
    # across the face: the range is the perpendicular distance over cos(angle)
    angles = np.linspace(-0.16, 0.16, 33)  # stays within the face from 3 BU away
    scan = caster(w, 5.5, 2.0, math.pi / 2, angles, 50.0)
    np.testing.assert_allclose(scan.ranges, 3.0 / np.cos(angles), rtol=0, atol=1e-12)
    # the south face runs west to east in its outline order: u = 0.5 - 3 tan(a)
    np.testing.assert_allclose(scan.face_u, 0.5 - 3.0 * np.tan(angles), atol=1e-12)


@pytest.mark.parametrize("caster", CASTERS)
def test_single_block_at_a_corner(caster):
    w = open_world([(5, 5)])
    # aimed exactly at the block's south-west corner (5, 5) from (2, 2)
    scan = caster(w, 2.0, 2.0, math.pi / 4, np.array([0.0]), 50.0)
    assert scan.ranges[0] == pytest.approx(3.0 * math.sqrt(2.0), abs=1e-9)
    np.testing.assert_allclose(scan.hit_xy[0], [5.0, 5.0], atol=1e-9)
    # just beside the corner: one side hits the west face, the other the south face
    eps = 1e-4
    left = caster(w, 2.0, 2.0, math.pi / 4 + eps, np.array([0.0]), 50.0)
    right = caster(w, 2.0, 2.0, math.pi / 4 - eps, np.array([0.0]), 50.0)
    assert left.face_ids[0] % 4 == 2 and right.face_ids[0] % 4 == 3
    # and a ray that passes the block by misses it
    miss = caster(w, 2.0, 2.0, math.pi / 4 + 0.5, np.array([0.0]), 50.0)
    assert math.isinf(miss.ranges[0]) and miss.colours[0] == -1 and miss.face_ids[0] == -1


@pytest.mark.parametrize("caster", CASTERS)
def test_no_ray_passes_between_diagonally_touching_blocks(caster):
    # blocks (5, 5) and (6, 6) touch at the vertex (6, 6); free cells (5, 6) and (6, 5)
    w = open_world([(5, 5), (6, 6)])
    vertex = np.array([6.0, 6.0])
    for ox, oy in [(3.0, 9.0), (3.5, 8.5), (4.2, 7.8), (9.0, 3.0), (8.6, 3.4)]:
        to_v = vertex - (ox, oy)
        base = math.atan2(to_v[1], to_v[0])
        dist = float(np.hypot(*to_v))
        angles = base + np.concatenate([[0.0], np.linspace(-1e-3, 1e-3, 41)])
        scan = caster(w, ox, oy, 0.0, angles, 50.0)
        assert np.all(scan.colours >= 0), (ox, oy)
        assert np.all(scan.ranges <= dist + 1e-6), (ox, oy)
        assert scan.ranges[0] == pytest.approx(dist, abs=1e-9)
    # with one of the two blocks removed, the same exact diagonal ray is stopped only by a
    # grazed corner (closed blocks), and rays slightly on the free side pass
    w1 = open_world([(5, 5)])
    scan = caster(w1, 3.5, 8.5, 0.0, np.array([-math.pi / 4 + 1e-3]), 50.0)
    assert math.isinf(scan.ranges[0])


def test_ray_along_a_grid_line_meets_blocks_on_either_side():
    w = open_world([(7, 3)])
    for caster in CASTERS:
        scan = caster(w, 2.5, 4.0, 0.0, np.array([0.0]), 50.0)  # along y = 4, the block's top
        assert scan.ranges[0] == pytest.approx(4.5, abs=1e-12)
        scan = caster(w, 2.5, 3.0, 0.0, np.array([0.0]), 50.0)  # along y = 3, its bottom
        assert scan.ranges[0] == pytest.approx(4.5, abs=1e-12)


def test_max_range_and_leaving_the_grid():
    w = open_world([(10, 5)])
    for caster in CASTERS:
        scan = caster(w, 1.5, 5.5, 0.0, np.array([0.0, math.pi]), 5.0)
        assert np.all(np.isinf(scan.ranges)) and np.all(scan.colours == -1)
        scan = caster(w, 1.5, 5.5, 0.0, np.array([0.0]), 8.5)
        assert scan.ranges[0] == pytest.approx(8.5)


def test_colours_are_the_block_cue_types():
    for code, cue in [(1, CueType.GREEN), (2, CueType.RED), (3, CueType.BLUE), (4, CueType.YELLOW)]:
        w = open_world([(5, 5)], code=code)
        for caster in CASTERS:
            assert caster(w, 5.5, 2.0, math.pi / 2, np.array([0.0]), 50.0).colours[0] == cue


LOOP = load_scenario("loop").world


def random_free_point(world, rng, radius=0.05):
    while True:
        x, y = rng.uniform(0, world.width), rng.uniform(0, world.height)
        if world.is_free(x, y, radius):
            return x, y


@settings(max_examples=150, deadline=None)
@given(
    fx=st.floats(0.0, 1.0),
    fy=st.floats(0.0, 1.0),
    heading=st.floats(-math.pi, math.pi),
)
def test_hit_points_lie_on_block_faces(fx, fy, heading):
    x, y = fx * LOOP.width, fy * LOOP.height
    if not LOOP.is_free(x, y, 0.01):
        return
    angles = np.linspace(-math.pi / 2, math.pi / 2, 181)
    scan = cast_rays(LOOP, x, y, heading, angles, 50.0)
    w = LOOP.width
    for i in np.flatnonzero(scan.hit):
        hx, hy = scan.hit_xy[i]
        cell, side = divmod(int(scan.face_ids[i]), 4)
        row, col = divmod(cell, w)
        assert LOOP.is_block(col, row)
        # the hit lies on the face's segment
        if side in (0, 2):
            assert hx == (col + 1 if side == 0 else col)
            assert row - 1e-9 <= hy <= row + 1 + 1e-9
        else:
            assert hy == (row + 1 if side == 1 else row)
            assert col - 1e-9 <= hx <= col + 1 + 1e-9
        # the face is exposed: the cell across it is free
        ddx, ddy = [(1, 0), (0, 1), (-1, 0), (0, -1)][side]
        assert not LOOP.is_block(col + ddx, row + ddy)
        # the range is the distance to the hit, along the ray
        a = heading + angles[i]
        assert scan.ranges[i] == pytest.approx(math.hypot(hx - x, hy - y), abs=1e-9)
        assert hx - x == pytest.approx(scan.ranges[i] * math.cos(a), abs=1e-9)
        # and nothing blocks the way there
        for t in np.linspace(0.0, scan.ranges[i], 25)[:-1]:
            assert LOOP.is_free(x + t * math.cos(a), y + t * math.sin(a), 0.0)


@pytest.mark.parametrize("name", ["loop", "loop:modified", "loop:shortcut", "arena", "redundant"])
def test_fast_caster_matches_reference(name):
    world = load_scenario(name).world
    rng = np.random.default_rng(11)
    angles = np.linspace(-math.pi / 2, math.pi / 2, 180)
    for _ in range(25):
        x, y = random_free_point(world, rng)
        heading = rng.uniform(-math.pi, math.pi)
        fast = cast_rays(world, x, y, heading, angles, 50.0)
        ref = cast_rays_reference(world, x, y, heading, angles, 50.0)
        np.testing.assert_allclose(fast.ranges, ref.ranges, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(fast.hit, ref.hit)
        # away from block corners (where faces tie) the face, colour and normal agree
        h = fast.hit & (fast.face_u > 1e-9) & (fast.face_u < 1 - 1e-9)
        np.testing.assert_array_equal(fast.face_ids[h], ref.face_ids[h])
        np.testing.assert_array_equal(fast.colours[h], ref.colours[h])
        np.testing.assert_allclose(fast.face_u[h], ref.face_u[h], atol=1e-9)
        np.testing.assert_array_equal(fast.normals[h], ref.normals[h])
        np.testing.assert_allclose(fast.hit_xy[fast.hit], ref.hit_xy[ref.hit], atol=1e-9)
