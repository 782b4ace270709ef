"""TUM files, SE(2) alignment, ATE and RPE against analytic cases and a brute-force reference."""

from __future__ import annotations

import math

import numpy as np
import pytest

from predinav.evaluation.trajectory import (
    Trajectory,
    TrajectoryError,
    align_se2,
    associate,
    ate,
    read_tum,
    rpe,
    se2_compose,
    se2_inverse,
    segment_pairs,
    trajectory_errors,
    write_tum,
)


def wandering(n: int = 400, seed: int = 0, step: float = 0.25) -> Trajectory:
    """A smooth random planar path: constant speed, a slowly varying turn rate."""
    rng = np.random.default_rng(seed)
    turn = np.convolve(rng.normal(0, 0.15, n), np.ones(15) / 15, mode="same")
    yaw = np.cumsum(turn)
    xy = np.cumsum(step * np.column_stack([np.cos(yaw), np.sin(yaw)]), axis=0)
    return Trajectory(np.arange(n) * 0.1 + 100.0, np.column_stack([xy, yaw]))


def test_trajectory_validation() -> None:
    with pytest.raises(TrajectoryError, match="increase strictly"):
        Trajectory([0.0, 0.0], np.zeros((2, 3)))
    with pytest.raises(TrajectoryError, match="pose 1 is not finite"):
        Trajectory([0.0, 1.0], [[0, 0, 0], [np.nan, 0, 0]])
    with pytest.raises(TrajectoryError, match=r"\(N, 3\)"):
        Trajectory([0.0], np.zeros((1, 2)))
    t = Trajectory([0.0, 1.0], [[0, 0, 3 * math.pi], [3.0, 4.0, 0]])
    assert t.yaw[0] == pytest.approx(-math.pi)
    assert t.path_length == pytest.approx(5.0)


def test_se2_inverse_and_compose() -> None:
    rng = np.random.default_rng(1)
    a = rng.normal(size=(50, 3))
    ident = se2_compose(a, se2_inverse(a))
    assert np.allclose(ident, 0.0, atol=1e-12)
    # compose agrees with 3x3 homogeneous matrices
    b = rng.normal(size=(50, 3))
    c = se2_compose(a, b)

    def mat(p: np.ndarray) -> np.ndarray:
        co, si = math.cos(p[2]), math.sin(p[2])
        return np.array([[co, -si, p[0]], [si, co, p[1]], [0, 0, 1]])

    for k in range(50):
        m = mat(a[k]) @ mat(b[k])
        assert np.allclose(m, mat(c[k]), atol=1e-12)


def test_tum_round_trip(tmp_path) -> None:
    traj = wandering(200)
    path = write_tum(tmp_path / "t.tum", traj, header="a test\ntwo lines")
    back = read_tum(path)
    assert np.allclose(back.t, traj.t, atol=1e-9)
    assert np.allclose(back.xy, traj.xy, atol=1e-8)
    dyaw = (back.yaw - traj.yaw + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(dyaw)) < 1e-8
    first = path.read_text().splitlines()[2].split()
    assert len(first) == 8 and float(first[3]) == 0.0  # z = 0


def test_tum_quaternion_convention(tmp_path) -> None:
    traj = Trajectory([0.0], [[1.0, 2.0, math.pi / 2]])
    line = write_tum(tmp_path / "q.tum", traj).read_text().split()
    qx, qy, qz, qw = map(float, line[4:])
    assert (qx, qy) == (0.0, 0.0)
    assert qz == pytest.approx(math.sin(math.pi / 4)) and qw == pytest.approx(math.cos(math.pi / 4))


@pytest.mark.parametrize(
    ("content", "line", "message"),
    [
        ("0 0 0 0 0 0 0 1\n1 0 0 0 0 0 1\n", 2, "expected 8 values"),
        ("# c\n0 0 0 0 0 0 0 1\n\n1 0 zero 0 0 0 0 1\n", 4, "not a number"),
        ("0 0 0 0 0 0 0 2\n", 1, "quaternion norm"),
        ("0 0 0 0.5 0 0 0 1\n", 1, "not planar"),
        ("0 0 0 0 0 0 0 1\n0 1 0 0 0 0 0 1\n", 2, "does not increase"),
        ("0 0 0 0 0 0 0 nan\n", 1, "non-finite"),
    ],
)
def test_read_tum_names_file_and_line(tmp_path, content: str, line: int, message: str) -> None:
    path = tmp_path / "bad.tum"
    path.write_text(content)
    with pytest.raises(TrajectoryError, match=message) as info:
        read_tum(path)
    assert f"bad.tum:{line}:" in str(info.value)


def test_read_tum_missing_and_empty(tmp_path) -> None:
    with pytest.raises(TrajectoryError, match="cannot read"):
        read_tum(tmp_path / "nope.tum")
    (tmp_path / "empty.tum").write_text("# nothing\n")
    with pytest.raises(TrajectoryError, match="no pose"):
        read_tum(tmp_path / "empty.tum")


def test_alignment_recovers_rigid_motion() -> None:
    ref = wandering(300)
    moved = ref.transformed(2.1, (-7.0, 3.5))
    al = align_se2(moved.xy, ref.xy)
    assert al.angle == pytest.approx(-2.1, abs=1e-12)
    c, s = math.cos(-2.1), math.sin(-2.1)
    expected_offset = -np.array([[c, -s], [s, c]]) @ np.array([-7.0, 3.5])
    assert np.allclose(al.offset, expected_offset, atol=1e-9)
    result = ate(ref, moved)
    assert result.rmse < 1e-9
    # the aligned headings coincide too
    dyaw = (result.aligned.yaw - ref.yaw + np.pi) % (2 * np.pi) - np.pi
    assert np.max(np.abs(dyaw)) < 1e-9
    # without alignment the error is the displacement
    assert ate(ref, moved, align=False).rmse > 1.0


def test_alignment_with_scale_and_no_reflection() -> None:
    ref = wandering(300)
    scaled = ref.transformed(-0.7, (1.0, 2.0), scale=0.5)
    assert ate(ref, scaled, with_scale=True).rmse < 1e-9
    assert ate(ref, scaled).rmse > 0.1
    # a mirrored copy cannot be aligned by a rotation: the error stays large
    mirrored = Trajectory(ref.t, np.column_stack([ref.xy[:, 0], -ref.xy[:, 1], -ref.yaw]))
    assert ate(ref, mirrored).rmse > 0.5


def test_ate_of_a_known_offset_pattern() -> None:
    # ref on a circle of radius r, est on the concentric circle of radius r + e at the same
    # angles, then moved rigidly: by symmetry the best rigid alignment undoes the motion, every
    # pose is e off, so ATE RMSE = e; a scale alignment removes it
    n, r, e = 72, 5.0, 0.3
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ref = Trajectory(np.arange(n), np.column_stack([r * np.cos(a), r * np.sin(a), a + np.pi / 2]))
    est = Trajectory(np.arange(n), np.column_stack([(r + e) * np.cos(a), (r + e) * np.sin(a),
                                                     a + np.pi / 2])).transformed(0.4, (2.0, 1.0))
    res = ate(ref, est)
    assert res.rmse == pytest.approx(e, rel=1e-9)
    assert np.allclose(res.errors, e, rtol=1e-9)
    assert ate(ref, est, with_scale=True).rmse < 1e-9


def test_rpe_constant_scale_drift() -> None:
    # the estimate travels 2 % too far on a straight line: the translation error of every
    # 10 m segment is 0.2 m, i.e. 2 %; no rotation error
    n = 1001
    x = np.linspace(0, 100, n)
    ref = Trajectory(np.arange(n), np.column_stack([x, np.zeros(n), np.zeros(n)]))
    est = Trajectory(np.arange(n), np.column_stack([1.02 * x, np.zeros(n), np.zeros(n)]))
    r = rpe(ref, est, delta=10.0, rel_tol=1e-9)
    assert r.pairs.shape[0] == n - 100  # every start with 10 m of path after it
    assert np.all(r.pairs[:, 1] - r.pairs[:, 0] == 100)
    assert r.trans_pct == pytest.approx(2.0, rel=1e-9)
    assert r.rot_deg_per_m == pytest.approx(0.0, abs=1e-12)
    # with evo's 10 % tolerance the last starts pair with the end (segments 9 to 10 m long),
    # each with an error of 2 % of its own length, averaged and divided by delta
    r = rpe(ref, est, delta=10.0)
    lengths = x[r.pairs[:, 1]] - x[r.pairs[:, 0]]
    assert r.pairs.shape[0] == n - 90
    assert r.trans_pct == pytest.approx(100 * np.mean(0.02 * lengths) / 10.0, rel=1e-9)


def test_rpe_constant_heading_drift() -> None:
    # reference: a straight line; estimate: the same speed, turning at a constant rate w (rad per
    # metre). Over a segment of length L the rotation error is w L, the translation error the
    # distance between the end of a chord of angle wL and a straight segment.
    n, w, L = 2001, 0.002, 10.0
    s = np.linspace(0, 200, n)
    ref = Trajectory(np.arange(n), np.column_stack([s, np.zeros(n), np.zeros(n)]))
    yaw = w * s
    est = Trajectory(np.arange(n), np.column_stack([np.sin(yaw) / w, (1 - np.cos(yaw)) / w, yaw]))
    r = rpe(ref, est, delta=L, rel_tol=1e-9)
    assert r.rot_deg_per_m == pytest.approx(math.degrees(w * L) / L, rel=1e-9)
    chord = np.array([math.sin(w * L) / w, (1 - math.cos(w * L)) / w])
    expected = float(np.hypot(*(chord - [L, 0.0])))
    assert r.trans_pct == pytest.approx(100 * expected / L, rel=1e-9)
    # invariant to a rigid motion of the estimate
    r2 = rpe(ref, est.transformed(1.0, (5.0, -3.0)), delta=L, rel_tol=1e-9)
    assert r2.trans_pct == pytest.approx(r.trans_pct, rel=1e-9)


def _evo_like_pairs(xy: np.ndarray, delta: float, tol: float) -> list[tuple[int, int]]:
    d = np.concatenate(([0.0], np.cumsum(np.linalg.norm(xy[:-1] - xy[1:], axis=1))))
    pairs = []
    for i in range(d.size - 1):
        here = d[i + 1:] - d[i]
        k = int(np.argmin(np.abs(here - delta)))
        if abs(here[k] - delta) <= tol:
            pairs.append((i, k + i + 1))
    return pairs


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_segment_pairs_equal_brute_force(seed: int) -> None:
    traj = wandering(500, seed=seed)
    rng = np.random.default_rng(seed)
    xy = traj.xy.copy()
    # pauses (repeated positions) and uneven steps make ties and gaps
    stop = rng.random(len(xy)) < 0.2
    for k in np.flatnonzero(stop):
        if k:
            xy[k] = xy[k - 1]
    for delta in (0.3, 2.0, 10.0):
        got = segment_pairs(xy, delta, 0.1)
        assert [tuple(p) for p in got.tolist()] == _evo_like_pairs(xy, delta, 0.1 * delta)


def test_segment_pairs_consecutive() -> None:
    x = np.arange(11.0)
    xy = np.column_stack([x, np.zeros(11)])
    got = segment_pairs(xy, 3.0, all_pairs=False)
    assert got.tolist() == [[0, 3], [3, 6], [6, 9]]


def test_rpe_too_short_and_mismatched() -> None:
    ref = wandering(20)
    with pytest.raises(TrajectoryError, match="shorter RPE segment"):
        rpe(ref, ref, delta=1000.0)
    with pytest.raises(TrajectoryError, match="associate"):
        rpe(ref, ref.subset(slice(0, 10)))


def test_associate_matches_timestamps() -> None:
    ref = wandering(100)
    est = Trajectory(ref.t[::3] + 0.004, ref.poses[::3])
    r, e = associate(ref, est, max_dt=0.01)
    assert len(r) == len(e) == len(est)
    assert np.array_equal(r.poses, ref.poses[::3])
    with pytest.raises(TrajectoryError, match="no timestamps"):
        associate(ref, Trajectory(ref.t + 0.05, ref.poses), max_dt=0.01)


def test_trajectory_errors_keys() -> None:
    ref = wandering(400)
    est = ref.transformed(0.3, (1.0, 1.0))
    errs = trajectory_errors(ref, est, delta=5.0)
    assert set(errs) == {"rpe_trans_pct", "rpe_rot_deg_per_m", "ate_rmse_m"}
    assert max(errs.values()) < 1e-6
