"""Each controller on a small hand-made scenario whose right answer is obvious.

- corridor_tasks.toml: a straight corridor; repeat follows it, homing comes back along it; its
  variants move two markers (the model copes) or every block by one BU (Sec. 5.5's failure mode).
- u_tasks.toml: a U-shaped corridor; its variant ``open`` cuts an opening through the wall
  between the arms. The shortcut takes it; with the opening closed it cannot.

One exploration per scenario is shared (copied) by the tests of that scenario.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from predinav.experiments.homing import homing_config, homing_run
from predinav.experiments.repeat import TaskConfig, build_graph, goal_run, repeat_run
from predinav.experiments.robustness import robustness_run
from predinav.experiments.shortcut import shortcut_run
from predinav.tasks import Controller, Outcome

HERE = Path(__file__).parent
CORRIDOR = str(HERE / "corridor_tasks.toml")
U_SHAPE = str(HERE / "u_tasks.toml")
SEED = 0


@pytest.fixture(scope="module")
def corridor():
    config = TaskConfig(scenario=CORRIDOR)
    return config, build_graph(config, SEED)


@pytest.fixture(scope="module")
def u_shape():
    config = TaskConfig(scenario=U_SHAPE, start_cell=2)
    return config, build_graph(config, SEED)


def test_corridor_exploration_is_a_chain(corridor) -> None:
    _, built = corridor
    seq = built.sequence
    assert seq == sorted(seq) and len(seq) == len(built.nav.graph) >= 7  # 13 BU at ~1.5 BU


def test_repeat_follows_the_corridor_to_its_end(corridor) -> None:
    config, built = corridor
    run = repeat_run(config, SEED, built)
    assert run.task.outcome is Outcome.REACHED
    assert run.figures["mean_deviation_bu"] <= 0.1
    # it stops where the last place cell was created, after going east all the way
    last = built.exploration.ground_truth[built.creation_step[built.sequence[-1]], :2]
    assert np.hypot(*(run.task.ground_truth[-1, :2] - last)) <= 0.4
    assert run.task.ground_truth[-1, 0] - run.task.ground_truth[0, 0] > 10.0


def test_homing_comes_back_to_the_start(corridor) -> None:
    """Visual odometry alone: along the corridor the way back is exact to a few tenths; across it
    the heading error made while turning round (a few degrees) drifts the agent sideways."""
    config, built = corridor
    run = homing_run(homing_config(scenario=CORRIDOR), SEED, built)
    assert run.task.outcome is Outcome.REACHED
    assert run.figures["final_error_bu"] <= 2.0  # the criterion
    start = built.exploration.ground_truth[0, :2]
    assert abs(run.task.ground_truth[-1, 0] - start[0]) <= 0.5
    assert run.figures["new_place_cells"] >= 5  # a new sequence on the way back (Sec. 4.9)
    assert run.task.ground_truth[0, 0] - run.task.ground_truth[-1, 0] > 10.0


def test_repeat_copes_with_a_few_moved_cues(corridor) -> None:
    config, built = corridor
    cfg = TaskConfig(scenario=CORRIDOR, variant="few_moved", context_update=False)
    run = robustness_run(cfg, SEED, built)
    assert run.reached and run.figures["reference_reached"]
    assert run.figures["mean_deviation_bu"] <= 0.2


def test_repeat_fails_when_most_cues_move_by_the_same_offset(corridor) -> None:
    """Sec. 5.5: "The system fails when a large amount of cues, larger than remaining cues, are
    moved with the same offset." Every block moved one BU north: the model localises on the moved
    cues and takes the agent along the moved corridor, about one BU from the learned route."""
    config, built = corridor
    cfg = TaskConfig(scenario=CORRIDOR, variant="shifted", context_update=False)
    run = robustness_run(cfg, SEED, built)
    assert run.figures["mean_deviation_bu"] >= 0.6
    dy = run.task.ground_truth[-1, 1] - run.reference.ground_truth[-1, 1]
    assert dy == pytest.approx(1.0, abs=0.3)


def test_shortcut_takes_the_opening(u_shape) -> None:
    config, built = u_shape
    cfg = TaskConfig(scenario=U_SHAPE, variant="open", start_cell=2)
    run = shortcut_run(cfg, SEED, built)
    f = run.figures
    assert run.task.outcome is Outcome.REACHED
    assert f["path_length_bu"] <= 0.7 * f["graph_route_length_bu"]
    # the short way crosses new ground by visual odometry (about 10 BU, no recognition needed on
    # the way): the agent stops where the model believes the goal is, within its drift
    assert f["final_error_bu"] <= 1.5
    # the way went through the opening (3 <= y <= 7 at the wall between the arms, 4 <= x <= 7)
    gt = run.task.ground_truth
    inside = (gt[:, 0] > 4.5) & (gt[:, 0] < 6.5)
    assert np.any(inside) and np.all((gt[inside, 1] > 3.0) & (gt[inside, 1] < 7.0))


def test_shortcut_goes_round_when_the_opening_is_closed(u_shape) -> None:
    config, built = u_shape
    run = shortcut_run(config, SEED, built)  # the same world as the exploration: no opening
    f = run.figures
    assert f["path_length_bu"] > 0.85 * f["graph_route_length_bu"]
    assert np.max(run.task.ground_truth[:, 1]) > 11.0  # by the top of the U


def test_goal_follows_the_shortest_sequence(u_shape) -> None:
    config, built = u_shape
    cfg = TaskConfig(scenario=U_SHAPE, start_cell=0)
    run = goal_run(cfg, SEED, -1, built)
    assert run.task.outcome is Outcome.REACHED
    assert run.extra["path"] == built.sequence
    assert run.figures["final_error_bu"] <= 0.6


class _Spinner(Controller):
    """A controller that only turns in place: the estimate never moves."""

    name = "spin"
    outcome = None
    target = None

    def command(self, nav, estimate):
        return ("turn", 0.05)


def test_run_ends_stuck_or_on_budget() -> None:
    from predinav.experiments.common import resolve_scenario, vision_params
    from predinav.model.navigator import Navigator
    from predinav.sim import Simulation
    from predinav.tasks import TaskParams, run_task

    scenario = resolve_scenario(CORRIDOR)
    params = TaskParams(stuck_window=60, max_steps=200)
    run = run_task(Simulation(scenario, vision_params(), 1), Navigator(), _Spinner(), params)
    assert run.outcome is Outcome.STUCK and run.steps == 61
    short = TaskParams(stuck_window=60, max_steps=30)
    run = run_task(Simulation(scenario, vision_params(), 1), Navigator(), _Spinner(), short)
    assert run.outcome is Outcome.BUDGET and run.steps == 31
