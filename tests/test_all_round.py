"""All-round contexts in the block world: a room's place cell, recorded facing north, is recognised
coming back facing south once the agent has looked around near it (and is not without them)."""

from __future__ import annotations

import numpy as np
import pytest

from predinav.experiments.common import vision_params
from predinav.model.params import NavigatorParams, PlaceCellParams
from predinav.session import Driver, RouteDriver, Session
from predinav.sim import Simulation, load_scenario_file

# an open room: pillars of all colours in its north part (y >= 11) and its south part (y <= 6),
# none across the middle, so that the view facing north and the view facing south from the
# centre share (almost) no cue
ROOM = '''
name = "room"
[world]
layout = """
#################
#...............#
#...R.......B...#
#.......Y.......#
#...............#
#..B.......R....#
#...............#
#...............#
#...............#
#...............#
#...............#
#...Y......#....#
#...............#
#......B......R.#
#..R............#
#...............#
#################
"""
[agent]
start = [8.5, 8.5, 90.0]
[route]
waypoints = [[8.5, 6.9], [12.5, 6.9], [12.5, 10.3], [8.5, 10.3], [8.5, 8.0]]
'''


class _Script(Driver):
    """The given commands, one per step."""

    def __init__(self, commands: list) -> None:
        self.commands = list(commands)

    def command(self, session: Session):
        return self.commands.pop(0) if self.commands else None


@pytest.fixture(scope="module")
def room(tmp_path_factory):
    path = tmp_path_factory.mktemp("all-round") / "room.toml"
    path.write_text(ROOM)
    return load_scenario_file(path)


def _visit(room, all_round: bool, seed: int) -> Session:
    """The first place cell is made at the centre facing north; the agent backs 1.6 BU south (a
    second place cell becomes active) and looks around on the spot there; then it goes round
    the room's east half and comes back to the centre from the north, facing south."""
    sim = Simulation(room, vision_params(), seed)
    # place cells at border cells only: the look around on the spot would otherwise make new
    # place cells (renew_turn_deg) instead of teaching the one there its other sides
    params = NavigatorParams(renew_turn_deg=None, place_cell=PlaceCellParams(all_round=all_round))
    session = Session(sim, params=params)
    back = [("forward", -room.speed)] * round(1.6 / room.speed)
    spin = [("turn", room.turn_rate)] * round(2 * np.pi / room.turn_rate)
    session.run(_Script(back + spin))
    assert session.navigator.active_id == 1  # the look around was not the first one's
    session.run(RouteDriver(sim))
    return session


@pytest.mark.parametrize("seed", [0, 1])
def test_the_room_place_cell_is_recognised_from_the_opposite_heading(room, seed):
    on = _visit(room, True, seed)
    recognised = [r for r in on.log.recognitions if r.to_cell == 0]
    assert len(recognised) == 1
    rec = recognised[0]
    assert rec.correct and rec.error_bu < 0.2
    facing = on.log.ground_truth[rec.step, 2]
    assert abs(np.angle(np.exp(1j * (facing + np.pi / 2)))) < np.deg2rad(20)  # facing south
    assert abs(on.log.ground_truth[0, 2] - np.pi / 2) < 1e-9  # recorded facing north
    # the paper's model: the first place cell never saw the south, and is not recognised
    off = _visit(room, False, seed)
    assert [r for r in off.log.recognitions if r.to_cell == 0] == []
    assert len(off.navigator.graph[0]) < len(on.navigator.graph[0])
