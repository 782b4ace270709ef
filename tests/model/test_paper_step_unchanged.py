"""Without self-motion the Navigator runs as it did before self-motion was added: the same
estimates, place cells and events, step for step, as a record made by the code of that time
(``data/make_paper_step_before_self_motion.py`` says how)."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from predinav.experiments.common import resolve_scenario, vision_params
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    NavigatorParams,
    RelocalisationParams,
)
from predinav.session import RouteDriver, Session
from predinav.sim import Simulation

RECORD = Path(__file__).parent / "data" / "paper_step_before_self_motion.npz"


def _before() -> NavigatorParams:
    """The defaults of the time: no place cell made after a turn, no refined frames, no lost
    and found and no heading prior (they came later, on purpose)."""
    return NavigatorParams(
        renew_turn_deg=None,
        grid_modules=(GridModuleParams(heading_weight=0.0),),
        graph=GraphParams(refine_steps=0),
        relocalisation=RelocalisationParams(enabled=False),
    )


def _all_on() -> NavigatorParams:
    p = _before()
    # the lost fragment's renewal and the continuity test came later, on purpose (they change
    # where the model, lost, makes place cells, and when it gets lost): off, the step is the
    # recorded one
    return replace(
        p,
        relaxation=replace(p.relaxation, enabled=True),
        relocalisation=replace(
            p.relocalisation, enabled=True, renew_quality=0.0, continuity_quality=None
        ),
        place_cell=replace(p.place_cell, all_round=True),
    )


def _run(name: str, params: NavigatorParams, steps: int) -> tuple[np.ndarray, np.ndarray]:
    sim = Simulation(resolve_scenario(name), vision_params(0.5, 0.01), 0)
    rows: list[tuple[float, float, float, int]] = []
    events: list[str] = []

    def hook(session, e) -> None:
        rows.append((*e.position, e.heading, -1 if e.place_cell is None else e.place_cell))
        events.append(" ".join(ev.name for ev in e.events))

    Session(sim, params=params, hooks=[hook]).run(RouteDriver(sim), max_steps=steps)
    return np.array(rows, dtype=float), np.array(events)


@pytest.mark.parametrize(
    ("key", "scenario", "params"),
    [("loop_paper", "loop", _before()), ("rooms_all_on", "generate:rooms:7", _all_on())],
)
def test_the_step_without_self_motion_is_the_one_recorded_before_it(key, scenario, params):
    record = np.load(RECORD)
    expected, expected_events = record[key], record[key + "_events"]
    got, events = _run(scenario, params, expected.shape[0])
    assert got.shape == expected.shape
    np.testing.assert_array_equal(got[:, 3], expected[:, 3])  # the same place cells
    assert events.tolist() == expected_events.tolist()
    # the same estimates: bit for bit where this machine's floating point is the recorder's
    # (it was, when this test was written); the tolerance only spares other CPUs' last bits
    np.testing.assert_allclose(got[:, :3], expected[:, :3], rtol=0, atol=1e-9)
