"""Cue detection from ray data, on hand-made layouts whose corners are known."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from predinav.context import Context, CueType
from predinav.errors import ContextError
from predinav.perception import CueParams, detect_cues, detect_face_cues, detect_geometric_cues
from predinav.sim import Pose, World, cast_rays, load_scenario

RAY_WIDTH = math.radians(1.0)
ANGLES = -math.pi / 2 + (np.arange(180) + 0.5) * math.pi / 180  # the eye's 180 rays
FACE_TYPES = (CueType.GREEN, CueType.RED, CueType.BLUE, CueType.YELLOW)


def grid(size_x: int, size_y: int, blocks: dict[tuple[int, int], int]) -> World:
    g = np.zeros((size_y, size_x), np.int8)
    for (c, r), code in blocks.items():
        g[r, c] = code
    return World(g)


def l_room() -> World:
    """Free space: x in [1, 9], y in [1, 4] plus x in [1, 4], y in [1, 9]; walls elsewhere."""
    g = np.ones((11, 11), np.int8)
    g[1:4, 1:9] = 0
    g[1:9, 1:4] = 0
    return World(g)


def view(world: World, pose: Pose):
    scan = cast_rays(world, pose.x, pose.y, pose.heading, ANGLES, 50.0)
    c, s = math.cos(pose.heading), math.sin(pose.heading)
    n = scan.normals
    ego_n = np.stack([c * n[:, 0] + s * n[:, 1], -s * n[:, 0] + c * n[:, 1]], axis=1)
    return scan, ego_n


def face_cues(world: World, pose: Pose, params: CueParams | None = None) -> Context:
    scan, ego_n = view(world, pose)
    return detect_face_cues(
        scan.angles, scan.ranges, scan.colours, scan.face_ids, scan.face_u, ego_n, params
    )


def world_points(ctx: Context, pose: Pose, cue_type: int) -> np.ndarray:
    return pose.to_world(ctx.of_type(cue_type)).reshape(-1, 2)


def assert_same_points(found: np.ndarray, expected: list, tol: float) -> None:
    """Every expected point found within tol, and nothing else found."""
    expected = np.asarray(expected, dtype=float).reshape(-1, 2)
    assert len(found) == len(expected), (found, expected)
    for p in expected:
        d = np.hypot(*(found - p).T)
        assert d.min() <= tol, (p, found)
    for q in found:
        d = np.hypot(*(expected - q).T)
        assert d.min() <= tol, (q, expected)


POSE_L = Pose(2.5, 2.5, math.radians(45.0))
L_INNER = [(9, 1), (9, 4), (4, 9), (1, 9)]  # re-entrant room corners in view ((1, 1) is behind)
L_OUTER = [(4, 4)]  # the salient corner of the L


def test_l_shaped_room_corners_from_faces_are_exact():
    ctx = face_cues(l_room(), POSE_L)
    assert_same_points(world_points(ctx, POSE_L, CueType.INNER_CORNER), L_INNER, 1e-9)
    assert_same_points(world_points(ctx, POSE_L, CueType.OUTER_CORNER), L_OUTER, 1e-9)
    assert len(ctx.of_type(CueType.COLOUR_CHANGE)) == 0


def test_l_shaped_room_corners_from_ranges_only():
    scan, _ = view(l_room(), POSE_L)
    ctx = detect_cues(scan.angles, scan.ranges)  # a range scanner: no colour, no faces
    for cue_type, expected in ((CueType.INNER_CORNER, L_INNER), (CueType.OUTER_CORNER, L_OUTER)):
        found = world_points(ctx, POSE_L, cue_type)
        for p in expected:  # within a ray's width
            tol = math.hypot(p[0] - POSE_L.x, p[1] - POSE_L.y) * RAY_WIDTH
            assert np.hypot(*(found - p).T).min() <= tol, (cue_type, p, found)
        assert len(found) == len(expected), (cue_type, found)
    assert set(ctx.types.tolist()) == {CueType.HIT, CueType.INNER_CORNER, CueType.OUTER_CORNER}
    hits = ctx.of_type(CueType.HIT)
    assert len(hits) >= 180 // CueParams().hit_stride - 2
    # every HIT cue is a hit point of the scan
    pts = np.stack([scan.ranges * np.cos(ANGLES), scan.ranges * np.sin(ANGLES)], axis=1)
    for h in hits:
        assert np.hypot(*(pts - h).T).min() < 1e-9


def wall_with_red_block() -> World:
    # a wall along row 5, x from 2 to 10, with a red block at column 5; nothing else
    blocks = {(c, 5): 1 for c in range(2, 10)}
    blocks[(5, 5)] = 2
    return grid(12, 12, blocks)


POSE_WALL = Pose(5.5, 2.0, math.pi / 2)  # 3 BU south of the wall, facing it


def test_wall_face_on_gives_one_cue_per_face_at_its_centre():
    ctx = face_cues(wall_with_red_block(), POSE_WALL)
    green = world_points(ctx, POSE_WALL, CueType.GREEN)
    red = world_points(ctx, POSE_WALL, CueType.RED)
    expected_green = [(c + 0.5, 5.0) for c in range(2, 10) if c != 5]
    assert_same_points(green, expected_green, 1e-9)
    assert_same_points(red, [(5.5, 5.0)], 1e-9)


def test_red_block_in_green_wall_gives_two_colour_changes():
    ctx = face_cues(wall_with_red_block(), POSE_WALL)
    changes = world_points(ctx, POSE_WALL, CueType.COLOUR_CHANGE)
    assert_same_points(changes, [(5.0, 5.0), (6.0, 5.0)], 1e-9)
    # the wall's ends are salient corners (its side faces are out of sight: occluding edges)
    assert_same_points(world_points(ctx, POSE_WALL, CueType.OUTER_CORNER), [(2, 5), (10, 5)], 1e-9)
    assert len(ctx.of_type(CueType.INNER_CORNER)) == 0


def test_colour_changes_without_faces_within_a_ray_width():
    scan, _ = view(wall_with_red_block(), POSE_WALL)
    ctx = detect_cues(scan.angles, scan.ranges, scan.colours)
    changes = world_points(ctx, POSE_WALL, CueType.COLOUR_CHANGE)
    for p in [(5.0, 5.0), (6.0, 5.0)]:
        tol = math.hypot(p[0] - POSE_WALL.x, p[1] - POSE_WALL.y) * RAY_WIDTH
        assert np.hypot(*(changes - p).T).min() <= tol
    assert len(changes) == 2
    # with colours, the subsampled hits carry the colour of their block
    assert CueType.RED in ctx.types and CueType.HIT not in ctx.types


def test_occluding_edges_are_the_near_side():
    # a pillar in front of a long wall: the pillar's two ends are outer corners, the wall
    # behind has no corner there; the wall's far ends (the world's edge) are outer corners
    blocks = {(c, 8): 1 for c in range(12)}
    blocks[(5, 4)] = 1
    world = grid(12, 12, blocks)
    pose = Pose(5.5, 1.5, math.pi / 2)
    ctx = face_cues(world, pose)
    expected = [(5, 4), (6, 4), (0, 8), (12, 8)]
    assert_same_points(world_points(ctx, pose, CueType.OUTER_CORNER), expected, 1e-9)
    assert len(ctx.of_type(CueType.INNER_CORNER)) == 0
    # from ranges alone the same edges are found within a ray's width
    scan, _ = view(world, pose)
    geo = detect_geometric_cues(scan.angles, scan.ranges)
    found = world_points(geo, pose, CueType.OUTER_CORNER)
    for p in expected:
        tol = math.hypot(p[0] - pose.x, p[1] - pose.y) * RAY_WIDTH * 1.01
        assert np.hypot(*(found - p).T).min() <= tol, (p, found)


def test_faces_seen_by_too_few_rays_are_dropped():
    world = l_room()
    all_faces = face_cues(world, POSE_L)
    strict = face_cues(world, POSE_L, CueParams(min_rays_per_face=4))
    n_all = sum(len(all_faces.of_type(t)) for t in FACE_TYPES)
    n_strict = sum(len(strict.of_type(t)) for t in FACE_TYPES)
    assert 0 < n_strict < n_all
    scan, _ = view(world, POSE_L)
    counts = np.unique(scan.face_ids[scan.hit], return_counts=True)[1]
    assert n_all == len(counts) and n_strict == int(np.sum(counts >= 4))


def test_motion_along_a_wall_moves_face_cues_with_it():
    # the aperture problem: face cues are objects, so they move exactly opposite to the agent
    world = wall_with_red_block()
    a, b = Pose(5.5, 2.0, 0.0), Pose(5.8, 2.0, 0.0)
    ca, cb = face_cues(world, a), face_cues(world, b)
    for t in FACE_TYPES:
        pa, pb = ca.of_type(t), cb.of_type(t)
        common = [p for p in pa if np.hypot(*(pb - (p - (0.3, 0.0))).T).min() < 1e-9]
        assert len(common) >= min(len(pa), len(pb)) - 1


def test_ray_data_is_validated():
    with pytest.raises(ContextError, match="increasing"):
        detect_cues(np.array([0.2, 0.1]), np.array([1.0, 1.0]))
    with pytest.raises(ContextError, match="shapes"):
        detect_cues(np.array([0.1, 0.2]), np.array([1.0]))
    with pytest.raises(ContextError, match="NaN"):
        detect_cues(np.array([0.1, 0.2]), np.array([1.0, np.nan]))
    with pytest.raises(ContextError, match="min_rays_per_face"):
        CueParams(min_rays_per_face=0)


def test_nothing_seen_gives_an_empty_context():
    ranges = np.full(180, np.inf)
    assert len(detect_cues(ANGLES, ranges)) == 0
    ctx = detect_face_cues(
        ANGLES, ranges, np.full(180, -1), np.full(180, -1), np.full(180, np.nan),
        np.zeros((180, 2)),
    )  # fmt: skip
    assert len(ctx) == 0


def vertex_blocks(world: World, vx: int, vy: int) -> list[int]:
    """Codes of the four cells around grid vertex (vx, vy): SW, SE, NW, NE."""
    return [world.code(vx - 1, vy - 1), world.code(vx, vy - 1), world.code(vx - 1, vy),
            world.code(vx, vy)]  # fmt: skip


LOOP_WORLD = load_scenario("loop").world


@settings(max_examples=120, deadline=None)
@given(fx=st.floats(0.0, 1.0), fy=st.floats(0.0, 1.0), heading=st.floats(-math.pi, math.pi))
def test_punctual_cues_are_true_corners_of_the_map(fx, fy, heading):
    # from the ray data alone, every corner and colour change found is one that the map has
    world = LOOP_WORLD
    x, y = fx * world.width, fy * world.height
    if not world.is_free(x, y, 0.2):
        return
    pose = Pose(x, y, heading)
    ctx = face_cues(world, pose)
    for t in (CueType.INNER_CORNER, CueType.OUTER_CORNER, CueType.COLOUR_CHANGE):
        for p in world_points(ctx, pose, t):
            v = np.round(p)
            assert np.allclose(p, v, atol=1e-9), (t, p)
            cells = vertex_blocks(world, int(v[0]), int(v[1]))
            blocked = [c != 0 for c in cells]
            diagonal = blocked in ([True, False, False, True], [False, True, True, False])
            if t == CueType.INNER_CORNER:
                assert sum(blocked) == 3 or diagonal, (p, cells)
            elif t == CueType.OUTER_CORNER:
                assert sum(blocked) == 1 or diagonal, (p, cells)
            else:
                # two neighbouring blocks of different colours along a straight wall
                pairs = [(0, 1), (2, 3), (0, 2), (1, 3)]
                assert sum(blocked) == 2 and not diagonal, (p, cells)
                assert any(cells[i] and cells[j] and cells[i] != cells[j] for i, j in pairs)


def test_full_circle_scan_is_closed():
    # a 360 degree range scan in a rectangular room: its four corners, one across the seam
    g = np.ones((8, 10), np.int8)
    g[1:7, 1:9] = 0  # interior [1, 9] x [1, 7]
    world = World(g)
    pose = Pose(3.0, 3.0, math.radians(200.0))  # the seam (ray 0 = behind) faces a corner
    angles = -math.pi + (np.arange(360) + 0.5) * math.pi / 180
    scan = cast_rays(world, pose.x, pose.y, pose.heading, angles, 50.0)
    ctx = detect_geometric_cues(scan.angles, scan.ranges)
    found = world_points(ctx, pose, CueType.INNER_CORNER)
    corners = [(1, 1), (9, 1), (9, 7), (1, 7)]
    for p in corners:
        tol = math.hypot(p[0] - pose.x, p[1] - pose.y) * RAY_WIDTH
        assert np.hypot(*(found - p).T).min() <= tol, (p, found)
    assert len(found) == 4 and len(ctx.of_type(CueType.OUTER_CORNER)) == 0
