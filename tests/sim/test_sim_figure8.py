"""Figure 8's panels draw what the eye saw, in the paper's colours."""

import numpy as np
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure

from predinav.context import CueType
from predinav.plotting import CUE_COLOURS, plot_context, plot_figure8
from predinav.sim import Simulation, load_scenario


def test_paper_colours():
    assert to_rgba(CUE_COLOURS[CueType.INNER_CORNER])[:3] == to_rgba("#ffe600")[:3]  # yellow
    assert to_rgba(CUE_COLOURS[CueType.OUTER_CORNER])[:3] == to_rgba("#00e5ff")[:3]  # cyan
    assert to_rgba(CUE_COLOURS[CueType.COLOUR_CHANGE])[:3] == to_rgba("#ff00ff")[:3]  # magenta


def test_context_panel_shows_every_cue_in_its_colour():
    sim = Simulation(load_scenario("loop"), seed=3)
    ctx = sim.observe().context
    fig, ax = plot_context(ctx, fig=Figure())
    drawn = {}
    for coll in ax.collections:
        offsets = np.asarray(coll.get_offsets())
        if len(offsets) == 0:
            continue
        colours = coll.get_edgecolor() if coll.get_facecolor().size == 0 else coll.get_facecolor()
        drawn[tuple(np.round(colours[0][:3], 3))] = offsets
    for t in np.unique(ctx.types):
        key = tuple(np.round(to_rgba(CUE_COLOURS[int(t)])[:3], 3))
        assert key in drawn, CueType(int(t)).name
        # drawn with straight ahead up and left to the left: (x, y) ego -> (-y, x) on screen
        expected = np.stack([-ctx.of_type(t)[:, 1], ctx.of_type(t)[:, 0]], axis=1)
        np.testing.assert_allclose(np.sort(drawn[key], axis=0), np.sort(expected, axis=0))


def test_figure8_has_its_three_panels():
    s = load_scenario("loop")
    sim = Simulation(s, seed=0)
    obs = sim.observe()
    fig, axes = plot_figure8(s.world, sim.true_pose, obs, sim.vision, fig=Figure())
    assert [a.get_title()[:3] for a in axes] == ["(a)", "(b)", "(c)"]
    assert axes[0].get_xlim() == (0.0, s.world.width)
