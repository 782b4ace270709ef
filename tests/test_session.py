"""The one run loop: what it records, when it stops, what it calls, and that it is repeatable."""

from __future__ import annotations

import math

import numpy as np
import pytest

from predinav.experiments.common import explore, resolve_scenario, vision_params
from predinav.session import (
    Driver,
    Recognition,
    RouteDriver,
    Session,
    SessionError,
    route_sequence,
    true_origin,
)
from predinav.sim import Simulation


@pytest.fixture(scope="module")
def corridor():
    return resolve_scenario("corridor")


def _session(scenario, seed=0):
    return Session(Simulation(scenario, vision_params(), seed))


class _Count(Driver):
    """Forward for ``n`` commands, counting what ``moved`` is told."""

    def __init__(self, n: int) -> None:
        self.n, self.moves = n, []

    def command(self, session):
        if len(self.moves) >= self.n:
            return None
        return ("forward", 0.05)

    def moved(self, result) -> None:
        self.moves.append(result)


def test_run_perceives_once_more_than_it_commands_and_calls_hooks_each_step(corridor):
    s = _session(corridor)
    seen: list[int] = []
    s.add_hook(lambda sess, est: seen.append(est.step))
    driver = _Count(7)
    assert s.run(driver) == "done"
    assert s.steps == 8 == len(seen) and seen == list(range(8))
    assert len(driver.moves) == 7 and all(m.distance == pytest.approx(0.05) for m in driver.moves)
    # the truth log holds the true positions the agent went through
    gt = s.log.ground_truth
    np.testing.assert_allclose(np.hypot(*np.diff(gt[:, :2], axis=0).T), 0.05, atol=1e-12)


def test_run_stops_at_max_steps_and_refuses_a_bad_limit(corridor):
    s = _session(corridor)
    assert s.run(_Count(100), max_steps=5) == "max_steps"
    assert s.steps == 5
    for bad in (0, -5, 2.5, True):
        with pytest.raises(SessionError, match="max_steps"):
            _session(corridor).run(_Count(3), max_steps=bad)


def test_a_session_takes_a_navigator_or_params_not_both(corridor):
    from predinav.model import Navigator
    from predinav.model.params import NavigatorParams

    with pytest.raises(SessionError, match="not both"):
        Session(Simulation(corridor), Navigator(), params=NavigatorParams())


def test_the_same_seed_gives_the_same_run_bit_for_bit(corridor):
    a, b = _session(corridor, 3), _session(corridor, 3)
    sim_a, sim_b = a.sim, b.sim
    a.run(RouteDriver(sim_a), max_steps=400)
    b.run(RouteDriver(sim_b), max_steps=400)
    for name in ("ground_truth", "local", "global_estimate", "place_cell", "quality"):
        np.testing.assert_array_equal(getattr(a.log, name), getattr(b.log, name))
    assert a.log.events == b.log.events


def test_explore_is_the_session_on_the_route(corridor):
    """explore() adds nothing of its own to the loop: the records are the session's."""
    rec = explore(corridor, seed=2, max_steps=300)
    s = _session(corridor, 2)
    s.run(RouteDriver(s.sim), max_steps=300)
    np.testing.assert_array_equal(rec.ground_truth, s.log.ground_truth)
    np.testing.assert_array_equal(rec.global_estimate, s.log.global_estimate)
    assert rec.cell_true_origin.keys() == s.log.cell_true_origin.keys()


def test_true_origin_inverts_the_pose_analytically():
    # a place cell whose frame is turned by 30 degrees against the world, origin at (2, 1)
    origin, turn = np.array([2.0, 1.0]), math.radians(30.0)
    local = np.array([0.4, -0.3, 0.2])  # the agent in the cell's frame, estimated heading 0.2
    c, s = math.cos(turn), math.sin(turn)
    world_xy = origin + np.array([c * local[0] - s * local[1], s * local[0] + c * local[1]])
    gt = np.array([world_xy[0], world_xy[1], local[2] + turn])
    np.testing.assert_allclose(true_origin(gt, local), origin, atol=1e-12)


def test_the_first_place_cell_is_where_the_agent_started(corridor):
    s = _session(corridor)
    s.perceive()
    np.testing.assert_allclose(s.log.cell_true_origin[0], s.start_pose[:2], atol=1e-12)
    np.testing.assert_allclose(s.global_pose, s.start_pose, atol=1e-12)


def test_recognitions_of_unknown_origin_are_not_judged():
    assert not Recognition(3, 1, 0, math.nan).judged
    assert not Recognition(3, 1, 0, math.nan).correct
    assert Recognition(3, 1, 0, 0.2).judged and Recognition(3, 1, 0, 0.2).correct
    assert not Recognition(3, 1, 0, 1.5).correct


def test_route_sequence_collapses_back_and_forth():
    assert route_sequence([-1, 0, 0, 1, 2, 1, 2, 3, 3, -1, 4]) == [0, 1, 2, 3, 4]
    assert route_sequence([0, 1, 0]) == [0]
    assert route_sequence(np.array([], int)) == []
