"""The map that corrects itself: SE(2) links, relaxed poses per place cell, the gate on closures."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.optimize import least_squares

from predinav.evaluation.global_estimate import GlobalEstimator, anchor
from predinav.experiments.common import explore, vision_params
from predinav.model.graph import NavigationGraph
from predinav.model.map_relaxation import MapRelaxation
from predinav.model.navigator import Navigator
from predinav.model.params import (
    GridModuleParams,
    MapRelaxationParams,
    NavigatorParams,
    ParameterError,
)
from predinav.model.posegraph import RelaxParams, se2_compose, wrap_angle

NO_GATE = MapRelaxationParams(enabled=True, relax=RelaxParams(gate_probability=None))


def _params(enabled: bool, **relax: object) -> NavigatorParams:
    # the paper's place cells (border cells only) and search (no heading prior), whose heading
    # errors the relaxation was measured against; the defaults' renewal after a turn is measured
    # on its own below. With the prior the links drift less (Eq. 3 off 0.08-0.19 BU after the
    # closure on seeds 0-3, against 0.13-0.58) and the relaxed map gains less (0.05-0.19)
    p = NavigatorParams(
        renew_turn_deg=None, grid_modules=(GridModuleParams(heading_weight=0.0),)
    )
    rp = replace(p.relaxation, enabled=enabled)
    if relax:
        rp = replace(rp, relax=replace(rp.relax, **relax))
    return replace(p, relaxation=rp)


def _square_graph(delta: float, sigma_xy: float, sigma_h: float, side: float = 2.0):
    """Four place cells on a square (aligned frames, as the model makes them); the creation link
    1->2 measures a rotation ``delta`` that is not there. Returns the graph and the links."""
    g = NavigationGraph()
    for _ in range(4):
        g.add_place_cell(np.zeros(1, np.int8), np.zeros((1, 2)))
    info = np.diag([sigma_xy**-2, sigma_xy**-2, sigma_h**-2])
    steps = [(side, 0.0), (0.0, side), (-side, 0.0), (0.0, -side)]
    rel = MapRelaxation(g, NO_GATE)
    g.link(0, 1, steps[0], information=info)
    rel.add_created(0, 1)
    g.link(1, 2, steps[1], delta, information=info)
    rel.add_created(1, 2)
    g.link(2, 3, steps[2], information=info)
    rel.add_created(2, 3)
    g.link(3, 0, steps[3], information=info, closure=True)
    return g, rel, steps, info


def test_a_heading_error_in_one_link_spreads_evenly_round_the_loop() -> None:
    # headings weighed far above positions: the rotations alone decide the headings. Around a
    # loop of 4 links whose measured rotations sum to delta, the least-squares residual of each
    # is -delta/4, so the headings are 0, -delta/4, delta/2, delta/4 (exact as sigma_h/sigma_xy
    # goes to 0; the positions' pull on them is (side * sigma_h / sigma_xy)^2 = 1.6e-7 here)
    delta = 0.2
    g, rel, _, _ = _square_graph(delta, sigma_xy=10.0, sigma_h=0.01)
    before = rel.pose(3)
    assert before[2] == pytest.approx(delta)  # chained: the error carried on
    assert rel.close_loop(3, 0)
    expected = np.array([0.0, -delta / 4, delta / 2, delta / 4])
    headings = np.array([g.pose(k)[2] for k in range(4)])
    np.testing.assert_allclose(headings, expected, atol=1e-5)
    assert rel.since_closure == 0.0


def _brute_force(links, info, n: int) -> np.ndarray:
    """An independent least squares of the same residuals (node 0 fixed at the origin)."""
    sqrt_info = np.linalg.cholesky(info).T

    def fun(v: np.ndarray) -> np.ndarray:
        x = np.vstack([np.zeros(3), v.reshape(n - 1, 3)])
        out = []
        for a, b, z in links:
            ca, sa = math.cos(x[a, 2]), math.sin(x[a, 2])
            d = x[b, :2] - x[a, :2]
            rel = np.array([ca * d[0] + sa * d[1], -sa * d[0] + ca * d[1], x[b, 2] - x[a, 2]])
            cz, sz = math.cos(z[2]), math.sin(z[2])
            e = rel[:2] - z[:2]
            r = np.array(
                [cz * e[0] + sz * e[1], -sz * e[0] + cz * e[1], wrap_angle(rel[2] - z[2])]
            )
            out.append(sqrt_info @ r)
        return np.concatenate(out)

    x0 = np.array([[2.0, 0, 0], [2, 2, 0], [0, 2, 0]]).ravel()
    res = least_squares(fun, x0, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return np.vstack([np.zeros(3), res.x.reshape(n - 1, 3)])


def test_the_square_with_the_model_s_weights_matches_a_brute_force_least_squares() -> None:
    delta = math.radians(5.0)
    g, rel, steps, info = _square_graph(delta, sigma_xy=0.2, sigma_h=math.radians(1.5))
    assert rel.close_loop(3, 0)
    links = [
        (0, 1, [*steps[0], 0.0]),
        (1, 2, [*steps[1], delta]),
        (2, 3, [*steps[2], 0.0]),
        (3, 0, [*steps[3], 0.0]),
    ]
    ref = _brute_force(links, info, 4)
    got = np.array([g.pose(k) for k in range(4)])
    np.testing.assert_allclose(got, ref, atol=1e-6)
    # the correction: the last cell's heading, delta when chained, is pulled back by 3/4 of it
    # or more, and the closure's own residual is a quarter of the misfit or less
    assert abs(got[3, 2]) <= delta / 4 + 1e-3


def test_link_frames_invert_exactly() -> None:
    g = NavigationGraph()
    for _ in range(2):
        g.add_place_cell(np.zeros(1, np.int8), np.zeros((1, 2)))
    info = np.diag([4.0, 9.0, 100.0])
    g.link(0, 1, [1.0, 0.5], 0.3, information=info, closure=True)
    fwd, back = g.edge(0, 1), g.edge(1, 0)
    np.testing.assert_allclose(se2_compose(fwd.pose, back.pose), np.zeros(3), atol=1e-15)
    assert back.closure and fwd.closure
    # covariance of the inverse: J C J^T, the information its inverse
    c, s = math.cos(0.3), math.sin(0.3)
    x, y = 1.0, 0.5
    jac = np.array([[-c, -s, s * x - c * y], [s, -c, c * x + s * y], [0, 0, -1.0]])
    cov = jac @ np.linalg.inv(info) @ jac.T
    np.testing.assert_allclose(np.linalg.inv(back.information), cov, atol=1e-12)
    # the paper's aligned frames: neighbours and Eq. 3 as before
    np.testing.assert_array_equal(g.neighbours(1)[0], [-1.0, -0.5])


def test_relaxation_params_are_checked() -> None:
    with pytest.raises(ParameterError, match="sigma_xy"):
        MapRelaxationParams(sigma_xy=0.0)
    with pytest.raises(ParameterError, match="min_quality"):
        MapRelaxationParams(min_quality=2.0)
    with pytest.raises(ParameterError, match="relaxation"):
        NavigatorParams(relaxation=RelaxParams())  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="relaxation"):
        Navigator().relaxation = "yes"  # type: ignore[assignment]


# real runs ----------------------------------------------------------------------------------
def _run(params: NavigatorParams, seed: int = 0):
    navs: list[Navigator] = []
    record = explore(
        "loop",
        seed=seed,
        vision=vision_params(0.5, 0.01),
        params=params,
        on_step=lambda nav, est: navs.append(nav) if not navs else None,
    )
    return record, navs[0]


@pytest.fixture(scope="module")
def run_on():
    return _run(_params(True), seed=1)


@pytest.fixture(scope="module")
def run_off():
    return _run(_params(False), seed=1)


def test_relaxation_off_gives_the_sums_of_the_links(run_off) -> None:
    record, nav = run_off
    g = nav.graph
    assert not g.has_poses and all(link.rotation == 0.0 for _, _, link in g.links())
    reach = g.reach_from(0)
    cells = np.asarray(record.place_cell)
    local = np.asarray(record.local)
    est = np.asarray(record.global_estimate)
    # the last steps, after the loop closure: Eq. 3 sums along the final graph
    for k in range(len(cells) - 10, len(cells)):
        c = int(cells[k])
        expected = anchor(record.start_pose, reach[c].position + local[k, :2], local[k, 2])
        np.testing.assert_array_equal(est[k], expected)


def test_relaxation_on_is_the_same_run_until_the_first_closure(run_on, run_off) -> None:
    on, nav_on = run_on
    off, _ = run_off
    first = min(r.step for r in on.recognitions)
    est_on = np.asarray(on.global_estimate)[:first]
    est_off = np.asarray(off.global_estimate)[:first]
    # composing poses with rotation 0 is the sum of the offsets, to the bit
    np.testing.assert_array_equal(est_on, est_off)
    assert nav_on.graph.has_poses and nav_on.map_relaxation.relaxations >= 1


def test_relaxation_corrects_the_map(run_on, run_off) -> None:
    """The final map: place cells nearer their true origins once the loop is relaxed."""

    def map_error(record, graph) -> float:
        world = GlobalEstimator(record.start_pose).world_cell_positions(graph)
        true = record.cell_true_origin
        return float(np.mean([np.hypot(*(world[c] - true[c][:2])) for c in world if c in true]))

    on, nav_on = run_on
    off, nav_off = run_off
    assert map_error(on, nav_on.graph) < 0.6 * map_error(off, nav_off.graph)


def test_relaxation_improves_the_map_of_the_defaults_too() -> None:
    """With the defaults' place cells made after turns the map drifts less to begin with, and
    relaxation still brings it nearer the truth (measured: by 35-45 % on seeds 0-2)."""

    def map_error(record, graph) -> float:
        world = GlobalEstimator(record.start_pose).world_cell_positions(graph)
        true = record.cell_true_origin
        return float(np.mean([np.hypot(*(world[c] - true[c][:2])) for c in world if c in true]))

    defaults = NavigatorParams()
    assert defaults.renew_turn_deg is not None
    on = _run(replace(defaults, relaxation=replace(defaults.relaxation, enabled=True)), seed=1)
    off = _run(replace(defaults, relaxation=replace(defaults.relaxation, enabled=False)), seed=1)
    assert map_error(on[0], on[1].graph) < map_error(off[0], off[1].graph)


def test_same_seed_same_run_bit_for_bit(run_on) -> None:
    record, nav = run_on
    again, nav2 = _run(_params(True), seed=1)
    np.testing.assert_array_equal(np.asarray(record.global_estimate), again.global_estimate)
    a, b = nav.graph.poses(), nav2.graph.poses()
    assert a.keys() == b.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_a_false_closure_is_rejected_unlinked_and_leaves_the_map(run_on) -> None:
    _, nav = run_on
    g = nav.graph
    mp = MapRelaxation.from_graph(_copy(g), nav.params.relaxation)
    g2 = mp.graph
    before = g2.poses()
    ids, poses = mp.map_arrays()
    # two place cells far apart on the map
    d = np.hypot(*(poses[:, None, :2] - poses[None, :, :2]).transpose(2, 0, 1))
    i, j = np.unravel_index(np.argmax(d), d.shape)
    a, b = int(ids[i]), int(ids[j])
    assert d[i, j] > 10.0 and not g2.has_edge(a, b)
    info = nav._link_information(0.8)
    # a recognition claiming b is 1.2 BU east of a, frames aligned
    g2.link(a, b, [1.2, 0.0], 0.0, information=info, closure=True)
    assert not mp.close_loop(a, b)
    assert not g2.has_edge(a, b) and (a, b) in mp.rejected
    after = g2.poses()
    # the true closures stay, and the map is where it was
    assert sum(link.closure for *_, link in g2.links()) == sum(
        link.closure for *_, link in g.links()
    )
    for k in before:
        np.testing.assert_allclose(after[k], before[k], atol=1e-6)


def _copy(g: NavigationGraph) -> NavigationGraph:
    out = NavigationGraph(g.place_cell_params)
    for pc in g.place_cells:
        out.add_place_cell(pc.types, pc.xy, pc.grid_cells)
    for a, b, link in g.links():
        out.link(a, b, link.offset, link.rotation, link.information, link.closure)
    out.set_poses(g.poses())
    return out


def test_scipy_and_gtsam_relax_a_real_map_alike(run_on) -> None:
    pytest.importorskip("gtsam")
    _, nav = run_on
    g = nav.graph
    results = {}
    for backend in ("scipy", "gtsam"):
        params = replace(nav.params.relaxation, relax=RelaxParams(backend=backend))
        # from the chained links (no poses), so that both start from the same place
        h = _copy(g)
        h.clear_poses()
        results[backend] = MapRelaxation.from_graph(h, params).map_arrays()
    (ia, pa), (ib, pb) = results["scipy"], results["gtsam"]
    np.testing.assert_array_equal(ia, ib)
    assert np.abs(pa[:, :2] - pb[:, :2]).max() < 1e-3
    assert np.abs(wrap_angle(pa[:, 2] - pb[:, 2])).max() < 1e-4


def test_eq3_from_the_relaxed_poses_points_nearer_the_true_place_cells(run_on, run_off) -> None:
    """Eq. 3 at the end of the run (after the closure), turned into the world by the agent's true
    pose, against each place cell's true origin: the relaxed map points better."""

    def eq3_error(record, nav) -> float:
        x, y, h = np.asarray(record.ground_truth)[-1]
        c, s = math.cos(h), math.sin(h)
        errs = []
        for cid, true in record.cell_true_origin.items():
            ego = nav.egocentric_position(cid)
            if ego is None:
                continue
            world = np.array([x + c * ego[0] - s * ego[1], y + s * ego[0] + c * ego[1]])
            errs.append(np.hypot(*(world - np.asarray(true)[:2])))
        return float(np.mean(errs))

    on, nav_on = run_on
    off, nav_off = run_off
    assert eq3_error(on, nav_on) < 0.75 * eq3_error(off, nav_off)


def test_the_tasks_eq3_for_every_place_cell_agrees_with_the_navigator(run_on) -> None:
    from predinav.tasks import egocentric_positions

    _, nav = run_on
    ego = egocentric_positions(nav)
    assert set(ego) == set(nav.graph.poses())
    for cid in list(ego)[::5]:
        np.testing.assert_allclose(ego[cid], nav.egocentric_position(cid), atol=1e-12)


def test_a_link_without_information_counts_as_a_perfect_match_of_the_module():
    """A map saved before links carried information: its links weigh what a quality-1 grid
    match of the same module would (sigma_xy grid spacings, sigma_heading_cells cells)."""
    g = NavigationGraph()
    for _ in range(3):
        g.add_place_cell(np.zeros(1, np.int8), np.zeros((1, 2)))
    g.link(0, 1, (1.0, 0.0))
    g.link(1, 2, (0.0, 1.0))
    p = MapRelaxationParams(enabled=True)
    rel = MapRelaxation.from_graph(g, p, spacing=0.5, n_hd_cells=180)
    sigma_xy, sigma_h = p.sigma_xy * 0.5, math.radians(p.sigma_heading_cells * 2.0)
    expected = np.diag([sigma_xy**-2, sigma_xy**-2, sigma_h**-2])
    for e in range(rel.pose_graph.n_edges):
        np.testing.assert_allclose(rel.pose_graph.edge(e)[3], expected, rtol=1e-12)


def test_a_link_removed_from_the_map_leaves_the_pose_graph_too() -> None:
    """Sec. 5.6 disconnects the loop closure: the relaxed poses must not follow it either."""
    from predinav.experiments.shortcut import disconnect_ends

    _, nav = _run(_params(True), seed=1)
    g, rel = nav.graph, nav.map_relaxation
    closures = {(min(a, b), max(a, b)) for a, b, link in g.links() if link.closure}
    assert closures
    sequence = sorted(g.ids)  # place cells in the order they were laid along the route
    removed = disconnect_ends(g, sequence, nav.unlink)
    assert {(min(a, b), max(a, b)) for a, b in removed} >= closures
    pg = rel.pose_graph
    kept = set()
    for e in range(pg.n_edges):
        if pg.active[e]:
            a, b = pg.edge(e)[:2]
            kept.add((min(a, b), max(a, b)))
    assert kept == {(a, b) for a, b, _ in g.edges()}
