"""Pose-graph relaxation: analytic loops, trees, the chi-square gate, both back ends."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
from scipy.optimize import minimize

from predinav.errors import DependencyMissing
from predinav.model.params import ParameterError
from predinav.model.posegraph import (
    PoseGraph,
    PoseGraphError,
    RelaxParams,
    information_from_sigmas,
    random_pose_graph,
    relaxation_cost,
    se2_compose,
    se2_relative,
    wrap_angle,
)

NO_GATE = RelaxParams(gate_probability=None)


def _square(delta: float, sigma_xy: float, sigma_heading: float, params: RelaxParams = NO_GATE):
    """A unit square driven anticlockwise (forward 1, turn left 90 degrees); link 1->2 measures a
    heading ``delta`` too large. Nodes start at the chained links."""
    truth = np.array(
        [[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2], [1.0, 1.0, math.pi], [0.0, 1.0, -math.pi / 2]]
    )
    z = np.array([1.0, 0.0, math.pi / 2])
    links = [z, z + [0.0, 0.0, delta], z, z]
    g = PoseGraph(params)
    pose = truth[0]
    g.add_node(0, pose)
    for k in range(1, 4):
        pose = se2_compose(pose, links[k - 1])
        g.add_node(k, pose)
    for k in range(4):
        g.add_edge(
            k,
            (k + 1) % 4,
            links[k],
            sigma_xy=sigma_xy,
            sigma_heading=sigma_heading,
            kind="loop" if k == 3 else "link",
        )
    return g, truth


def test_square_loop_spreads_a_heading_error_evenly() -> None:
    # Heading information 1/0.01^2 against translation information 1/1^2 over links of length
    # L = 1: the heading subproblem decouples up to eps = (sigma_heading L / sigma_xy)^2 = 1e-4.
    # Decoupled, equal information on the 4 edges spreads the loop's heading misclosure delta
    # evenly: every heading residual is -delta/4, so the headings of nodes 1, 2, 3 end up off by
    # -delta/4, +delta/2, +delta/4. Given those headings, the translation subproblem is
    # sum_e |t_b - t_a - R(th_a) t_z|^2 around one cycle: each edge takes a quarter of the
    # misclosure m = sum_e R(th_a) t_z.
    delta, eps = math.radians(8.0), 1e-4
    g, truth = _square(delta, sigma_xy=1.0, sigma_heading=0.01)
    before = g.residuals()
    assert abs(before[3, 2] + delta) < 1e-12  # the closing edge saw the whole misclosure
    res = g.relax()
    assert res.success and res.chi2_final < res.chi2_initial
    r = g.residuals()
    assert np.abs(r[:, 2] + delta / 4).max() < eps * delta
    heading = truth[:, 2] + np.array([0.0, -delta / 4, delta / 2, delta / 4])
    assert np.abs(wrap_angle(g.poses[:, 2] - heading)).max() < eps * delta
    step = np.stack([np.cos(heading), np.sin(heading)], axis=1)  # R(th_a) t_z, t_z = (1, 0)
    misclosure = step.sum(axis=0)
    expected = np.zeros((4, 2))
    for k in range(1, 4):
        expected[k] = expected[k - 1] + step[k - 1] - misclosure / 4
    assert np.abs(g.poses[:, :2] - expected).max() < eps * delta
    # the corner the chained links put 8 degrees off is now off by delta/2 at most
    assert np.abs(wrap_angle(g.poses[:, 2] - truth[:, 2])).max() < 0.5 * delta + eps * delta


def test_the_gauge_does_not_move() -> None:
    g, _ = random_pose_graph(150, 0.05, seed=1, params=NO_GATE)
    first = g.pose(0)
    g.relax()
    assert np.array_equal(g.pose(0), first)  # bit for bit: it is not a variable
    assert g.gauge == 0
    g.set_gauge(70)
    held = g.pose(70)
    g.add_loop_closure(
        10,
        70,
        se2_relative(g.pose(10), g.pose(70)) + [0.3, 0.0, 0.05],
        sigma_xy=0.05,
        sigma_heading=0.005,
    )
    g.relax()
    assert np.array_equal(g.pose(70), held)
    assert not np.array_equal(g.pose(0), first)  # the rest did move


def test_a_tree_relaxes_to_its_chained_poses() -> None:
    # no loop: every edge can be met exactly, and only the chained poses do it
    rng = np.random.default_rng(5)
    n = 60
    parent = [int(rng.integers(0, k)) for k in range(1, n)]
    z = np.column_stack([rng.normal(0, 1, (n - 1, 2)), rng.uniform(-math.pi, math.pi, n - 1)])
    chained = np.zeros((n, 3))
    chained[0] = (2.0, -1.0, 0.3)
    for k in range(1, n):
        chained[k] = se2_compose(chained[parent[k - 1]], z[k - 1])
    g = PoseGraph(NO_GATE)
    g.add_node(0, chained[0])
    for k in range(1, n):  # start far from the answer: headings off by up to 0.5 rad
        g.add_node(k, chained[k] + rng.normal(0.0, [0.5, 0.5, 0.3]))
        g.add_edge(parent[k - 1], k, z[k - 1], sigma_xy=0.1, sigma_heading=0.02)
    res = g.relax()
    assert res.success and res.chi2_final < 1e-18
    assert np.abs(g.poses[:, :2] - chained[:, :2]).max() < 1e-9
    assert np.abs(wrap_angle(g.poses[:, 2] - chained[:, 2])).max() < 1e-9


def _cost(x: np.ndarray, edges: np.ndarray, z: np.ndarray, info: np.ndarray) -> float:
    """The objective written out from its definition, pose by pose."""
    total = 0.0
    for (a, b), zi, ii in zip(edges, z, info, strict=True):
        ca, sa = math.cos(x[a, 2]), math.sin(x[a, 2])
        dx, dy = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1]
        rel = np.array([ca * dx + sa * dy, -sa * dx + ca * dy, x[b, 2] - x[a, 2]])
        cz, sz = math.cos(zi[2]), math.sin(zi[2])
        ex, ey = rel[0] - zi[0], rel[1] - zi[1]
        r = np.array(
            [
                cz * ex + sz * ey,
                -sz * ex + cz * ey,
                (rel[2] - zi[2] + math.pi) % (2 * math.pi) - math.pi,
            ]
        )
        total += float(r @ ii @ r)
    return total


def test_optimum_matches_a_brute_force_minimiser() -> None:
    g, _ = random_pose_graph(25, 0.3, seed=2, params=NO_GATE)
    m = g.n_edges
    edges = np.array([[g.keys.index(g.edge(e)[0]), g.keys.index(g.edge(e)[1])] for e in range(m)])
    z = np.array([g.edge(e)[2] for e in range(m)])
    info = np.array([g.edge(e)[3] for e in range(m)])
    x0 = g.poses
    g.relax()

    def f(v: np.ndarray) -> float:
        return _cost(np.vstack([x0[:1], v.reshape(-1, 3)]), edges, z, info)

    ref = minimize(f, x0[1:].ravel(), method="BFGS", options={"gtol": 1e-9, "maxiter": 20000})
    assert g.chi2() == pytest.approx(ref.fun, rel=1e-7)
    assert g.chi2() <= ref.fun * (1 + 1e-9)
    best = ref.x.reshape(-1, 3)
    assert np.abs(g.poses[1:, :2] - best[:, :2]).max() < 1e-4
    assert np.abs(wrap_angle(g.poses[1:, 2] - best[:, 2])).max() < 1e-5


def _with_false_closures(n: int, seed: int, n_false: int, params: RelaxParams):
    g, truth = random_pose_graph(n, 0.05, seed, params=params)
    rng = np.random.default_rng(seed + 100)
    false = []
    for _ in range(n_false):
        a, b = sorted(int(v) for v in rng.choice(n, 2, replace=False))
        # a place seen again that is not the same place: claims the two are 0.4 apart
        false.append(g.add_loop_closure(a, b, [0.4, 0.0, 0.1], sigma_xy=0.05, sigma_heading=0.005))
    return g, truth, false


@pytest.mark.parametrize("backend", ["scipy", "gtsam"])
def test_false_closures_are_rejected_and_true_ones_kept(backend: str) -> None:
    if backend == "gtsam":
        pytest.importorskip("gtsam")
    params = RelaxParams(backend=backend)
    g, truth, false = _with_false_closures(300, seed=3, n_false=2, params=params)
    clean, _ = random_pose_graph(300, 0.05, 3, params=NO_GATE)
    res = g.relax()
    assert sorted(r.edge for r in res.rejected) == sorted(false)
    for r in res.rejected:
        assert r.statistic > r.threshold and r.dof == 3
        assert r.threshold == pytest.approx(16.266, abs=1e-3)  # chi2(3) 0.999 quantile
    assert g.active.sum() == clean.n_edges  # every true closure kept
    clean.relax()
    # the map is the one without the false closures, not a folded one
    assert np.abs(g.poses[:, :2] - clean.poses[:, :2]).max() < 1e-5
    assert np.abs(g.poses[:, :2] - truth[:, :2]).max() < 1.0


def test_without_the_gate_a_false_closure_folds_the_map() -> None:
    g, truth, _ = _with_false_closures(300, seed=3, n_false=2, params=NO_GATE)
    clean, _ = random_pose_graph(300, 0.05, 3, params=NO_GATE)
    g.relax()
    clean.relax()
    assert np.abs(g.poses[:, :2] - clean.poses[:, :2]).max() > 1.0


def test_normalised_statistic_is_the_rise_in_chi2_the_edge_causes() -> None:
    # For a linear model, r^T C^-1 r of an edge equals chi2(optimum with it) - chi2(without it);
    # small noise keeps the pose graph close to linear.
    g, _ = random_pose_graph(120, 0.1, seed=4, params=NO_GATE)
    g.relax()
    loops, stat, dof = g.gate_statistics()
    assert (dof == 3).all() and loops.size >= 5
    full = g.chi2()
    for k in range(5):
        h, _ = random_pose_graph(120, 0.1, seed=4, params=NO_GATE)
        h.remove_edge(int(loops[k]))
        h.relax()
        assert stat[k] == pytest.approx(full - h.chi2(), rel=1e-3, abs=1e-6)
    # and never smaller than the plain weighted residual r^T I r
    weighted = g.edge_chi2()[loops]
    assert (stat >= weighted - 1e-12).all()
    assert (stat > 1.5 * weighted).any()


def test_screening_skips_only_edges_that_pass() -> None:
    g, _ = random_pose_graph(400, 0.05, seed=6)
    g.relax()
    g.add_loop_closure(
        30, 300, se2_relative(g.pose(30), g.pose(300)), sigma_xy=0.05, sigma_heading=0.005
    )
    p = g.params.gate_probability
    loops, screened, _ = g._screened_statistics(p)
    loops2, exact, dof = g.gate_statistics()
    assert np.array_equal(loops, loops2)
    computed = ~np.isnan(screened)
    assert 0 < computed.sum() < loops.size  # the new closure, and not every old one
    assert loops[-1] in loops[computed]
    assert np.allclose(screened[computed], exact[computed], rtol=1e-12)
    from scipy.stats import chi2

    assert (exact[~computed] < 0.8 * chi2.ppf(p, 3) * 1.01).all()
    assert (dof == 3).all()


def test_an_edge_nothing_else_constrains_is_not_testable() -> None:
    g = PoseGraph()
    g.add_node(0, [0.0, 0.0, 0.0])
    g.add_node(1, [1.0, 0.0, 0.0])
    g.add_loop_closure(0, 1, [5.0, 0.0, 0.0], sigma_xy=0.01, sigma_heading=0.01)
    res = g.relax()
    assert res.rejected == ()
    loops, stat, dof = g.gate_statistics()
    assert dof.tolist() == [0] and stat.tolist() == [0.0]
    assert np.allclose(g.pose(1), [5.0, 0.0, 0.0])


def test_unconnected_parts_are_held_by_their_first_node() -> None:
    g = PoseGraph(NO_GATE)
    for k in range(3):
        g.add_node(k, [float(k), 0.0, 0.0])
    for k in range(3, 6):
        g.add_node(k, [float(k), 5.0, 0.0])
    g.add_edge(0, 1, [1.1, 0.0, 0.0], sigma_xy=0.1, sigma_heading=0.1)
    g.add_edge(1, 2, [1.1, 0.0, 0.0], sigma_xy=0.1, sigma_heading=0.1)
    g.add_edge(3, 4, [0.9, 0.0, 0.0], sigma_xy=0.1, sigma_heading=0.1)
    g.add_edge(4, 5, [0.9, 0.0, 0.0], sigma_xy=0.1, sigma_heading=0.1)
    g.relax()
    assert np.allclose(g.poses[:, 0], [0.0, 1.1, 2.2, 3.0, 3.9, 4.8], atol=1e-9)


def test_incremental_relaxations_reach_the_batch_optimum() -> None:
    batch, _ = random_pose_graph(200, 0.05, seed=7, params=NO_GATE)
    batch.relax()
    inc = PoseGraph()
    src, _ = random_pose_graph(200, 0.05, seed=7, params=NO_GATE)
    initial = src.poses
    order = sorted(range(src.n_edges), key=lambda e: max(src.edge(e)[:2]))
    inc.add_node(0, initial[0])
    for e in order:
        a, b, z, info = src.edge(e)
        if b not in inc:  # a new node starts where its link puts it from the current estimate
            inc.add_node(b, se2_compose(inc.pose(a), z))
        inc.add_edge(a, b, z, information=info, kind="loop" if src.loop[e] else "link")
        if src.loop[e]:
            assert inc.relax().rejected == ()
    inc.relax()
    assert np.abs(inc.poses[:, :2] - batch.poses[:, :2]).max() < 1e-6
    assert inc.chi2() == pytest.approx(batch.chi2(), rel=1e-9)


def test_trf_and_gauss_newton_agree() -> None:
    a, _ = random_pose_graph(150, 0.05, seed=8, params=NO_GATE)
    b, _ = random_pose_graph(
        150, 0.05, seed=8, params=RelaxParams(method="trf", gate_probability=None)
    )
    a.relax()
    assert b.relax().success
    assert a.chi2() == pytest.approx(b.chi2(), rel=1e-8)
    assert np.abs(a.poses[:, :2] - b.poses[:, :2]).max() < 1e-6


def test_same_input_same_output_bit_for_bit() -> None:
    runs = []
    for _ in range(2):
        g, _, _ = _with_false_closures(300, seed=9, n_false=1, params=RelaxParams())
        res = g.relax()
        runs.append((g.poses, res))
    assert np.array_equal(runs[0][0], runs[1][0])
    assert runs[0][1] == runs[1][1]
    assert len(runs[0][1].rejected) == 1


@pytest.mark.parametrize("seed", [10, 11, 12])
def test_scipy_and_gtsam_reach_the_same_optimum(seed: int) -> None:
    pytest.importorskip("gtsam")
    # GTSAM's residual is Log(Z^-1 X_a^-1 X_b), the g2o one (t, wrapped heading): they differ in
    # the translation by about |r_t| |r_heading| / 2 per edge (5 cm x 5 mrad here), so the two
    # optima agree to well under 1e-3 of the 5 cm measurement noise.
    a, truth = random_pose_graph(400, 0.05, seed, params=NO_GATE)
    b, _ = random_pose_graph(
        400, 0.05, seed, params=RelaxParams(backend="gtsam", gate_probability=None)
    )
    ra, rb = a.relax(), b.relax()
    assert ra.success and rb.success
    dxy = np.abs(a.poses[:, :2] - b.poses[:, :2]).max()
    dth = np.abs(wrap_angle(a.poses[:, 2] - b.poses[:, 2])).max()
    assert dxy < 5e-5 and dth < 5e-6
    assert a.chi2() == pytest.approx(b.chi2(), rel=1e-4)
    assert np.abs(b.pose(0) - truth[0]).max() < 1e-8  # GTSAM holds the gauge by a tight prior
    # and they stay together as the map grows incrementally
    for g in (a, b):
        g.add_loop_closure(
            5, 390, se2_relative(truth[5], truth[390]), sigma_xy=0.05, sigma_heading=0.005
        )
        g.relax()
    assert np.abs(a.poses[:, :2] - b.poses[:, :2]).max() < 5e-5


def test_bad_input_gets_a_clear_error() -> None:
    g = PoseGraph()
    g.add_node(0, [0.0, 0.0, 0.0])
    with pytest.raises(PoseGraphError, match="already exists"):
        g.add_node(0, [1.0, 0.0, 0.0])
    with pytest.raises(PoseGraphError, match="3 finite numbers"):
        g.add_node(1, [1.0, np.nan, 0.0])
    with pytest.raises(PoseGraphError, match="keys are ints"):
        g.add_node("a", [1.0, 0.0, 0.0])  # type: ignore[arg-type]
    g.add_node(1, [1.0, 0.0, 0.0])
    with pytest.raises(PoseGraphError, match="no node 7"):
        g.add_edge(0, 7, [1.0, 0.0, 0.0], sigma_xy=0.1, sigma_heading=0.1)
    with pytest.raises(PoseGraphError, match="two different nodes"):
        g.add_edge(1, 1, [1.0, 0.0, 0.0], sigma_xy=0.1, sigma_heading=0.1)
    with pytest.raises(PoseGraphError, match="needs sigma_xy"):
        g.add_edge(0, 1, [1.0, 0.0, 0.0])
    with pytest.raises(PoseGraphError, match="not both"):
        g.add_edge(0, 1, [1.0, 0.0, 0.0], sigma_xy=0.1, sigma_heading=0.1, information=np.eye(3))
    with pytest.raises(PoseGraphError, match="positive definite"):
        g.add_edge(0, 1, [1.0, 0.0, 0.0], information=np.diag([1.0, 1.0, 0.0]))
    with pytest.raises(PoseGraphError, match="sigma_heading must be a positive"):
        information_from_sigmas(0.1, -1.0)
    with pytest.raises(PoseGraphError, match="no edge 3"):
        g.remove_edge(3)
    with pytest.raises(PoseGraphError, match="nothing to relax"):
        PoseGraph().relax()
    with pytest.raises(ParameterError, match="backend"):
        RelaxParams(backend="ceres")  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="gate_probability"):
        RelaxParams(gate_probability=1.0)
    with pytest.raises(PoseGraphError, match="no loop closure"):
        relaxation_cost(50, 0.0, seed=0)


def test_gtsam_missing_says_what_to_install(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "gtsam", None)  # import gtsam now raises ImportError
    with pytest.raises(DependencyMissing, match=r'pip install "predinav\[posegraph\]"'):
        PoseGraph(RelaxParams(backend="gtsam"))


def test_relaxation_cost_is_measured() -> None:
    seconds = relaxation_cost(100, 0.05, seed=0)
    assert math.isfinite(seconds) and seconds > 0.0
