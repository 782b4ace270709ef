"""Grid modules (Sec. 4.4-4.5, Eq. 2 and 5): localisation from known offsets, torus, border."""

import numpy as np
import pytest
from model_synth import observe, scattered_cues

from predinav.model.grid_module import GridModule
from predinav.model.head_direction import HeadDirectionCells
from predinav.model.params import GridModuleParams, ParameterError
from predinav.model.place_cell import PlaceCell

HD = HeadDirectionCells()


def _world(seed: int = 3):
    return scattered_cues(np.random.default_rng(seed), n=120, size=8.0, n_types=3)


@pytest.mark.parametrize(
    ("dx", "dy", "deg"),
    [(0.37, -0.21, 7.3), (1.1, 0.6, -20.0), (-0.8, 1.2, 45.5), (0.0, 0.0, 0.0), (1.4, -1.4, 170.2)],
)
@pytest.mark.parametrize("noisy", [False, True])
def test_fixed_context_from_known_offsets(dx, dy, deg, noisy):
    types, xy = _world()
    stored = observe(types, xy, (0.0, 0.0, 0.0))
    module = GridModule()
    module.load(PlaceCell(0, stored.types, stored.xy))
    rng = np.random.default_rng(7) if noisy else None
    seen = observe(types, xy, (dx, dy, np.deg2rad(deg)), rng, 0.5, 0.01)
    m = module.localise(seen.types, seen.xy, HD.angles, np.arange(360), np.zeros(2), None)
    assert m is not None
    assert np.hypot(m.position[0] - dx, m.position[1] - dy) < 0.1
    err = np.rad2deg(np.angle(np.exp(1j * (m.heading - np.deg2rad(deg)))))
    assert abs(err) < 1.0
    # Eq. 2's coarse pair is the grid cell nearest to the truth (the refinement starts there)
    assert max(abs(m.coarse_cell[0] - dx / 0.3), abs(m.coarse_cell[1] - dy / 0.3)) <= 1.0


def test_tracking_window_ignores_far_cells():
    # a periodic scene (an alias every 1 BU along x): the full search may pick an alias, the
    # window around the predicted position does not
    xs = np.arange(-6, 7, dtype=float)
    types = np.zeros(xs.size * 2, int)
    xy = np.concatenate(
        [np.stack([xs, np.full(xs.size, 2.0)], 1), np.stack([xs, np.full(xs.size, -2.0)], 1)]
    )
    stored = observe(types, xy, (0.0, 0.0, 0.0))
    module = GridModule()
    module.load(PlaceCell(0, stored.types, stored.xy))
    seen = observe(types, xy, (0.2, 0.0, 0.0))
    idx, angles = HD.window(0.0, 5.0)
    m = module.localise(seen.types, seen.xy, angles, idx, np.array([0.15, 0.0]), radius=2)
    assert abs(m.position[0] - 0.2) < 0.05 and abs(m.position[1]) < 0.05


def test_torus_geometry_and_border_cells():
    module = GridModule(GridModuleParams(size=11, spacing=0.3))
    assert module.cells.shape == (121, 2)
    assert module.offsets.min() == pytest.approx(-1.5) and module.offsets.max() == pytest.approx(
        1.5
    )
    assert module.cell_of(np.array([0.31, -0.29])) == (1, -1)
    # wrapping: offset 6 is the cell -5 of the torus
    assert tuple(module.wrap(np.array([6, -6]))) == (-5, 5)
    assert module.toric_distance((6, 0)) == 5
    border = [tuple(c) for c in module.cells if module.toric_distance(c) == 5]
    assert len(border) == 121 - 81  # the outer ring of an 11 x 11 sheet
    assert not module.is_border(np.array([1.34, 1.34]))
    assert module.is_border(np.array([1.36, 0.0]))
    assert module.is_border(np.array([-0.2, -1.4]))


def test_rotated_module_lattice():
    module = GridModule(GridModuleParams(orientation_deg=30.0))
    off = module.cells_to_offsets(np.array([[1, 0]]))[0]
    np.testing.assert_allclose(off, 0.3 * np.array([np.cos(np.pi / 6), np.sin(np.pi / 6)]))
    assert module.cell_of(off) == (1, 0)


def test_barycenter_is_inside_the_best_cells_neighbourhood():
    types, xy = _world(4)
    stored = observe(types, xy, (0.0, 0.0, 0.0))
    module = GridModule(GridModuleParams(refinement=False))
    module.load(PlaceCell(0, stored.types, stored.xy))
    seen = observe(types, xy, (0.5, 0.2, 0.0))
    m = module.localise(seen.types, seen.xy, np.zeros(1), np.zeros(1, int), np.zeros(2), None)
    best = np.array(m.coarse_cell) * 0.3
    assert np.all(np.abs(m.barycenter - best) <= 0.3 + 1e-12)
    np.testing.assert_array_equal(m.position, m.barycenter)  # no refinement asked


def test_full_activity_peaks_at_the_true_cell():
    types, xy = _world(5)
    stored = observe(types, xy, (0.0, 0.0, 0.0))
    module = GridModule()
    module.load(PlaceCell(0, stored.types, stored.xy))
    seen = observe(types, xy, (0.6, -0.3, 0.0))
    act = module.full_activity(seen.types, seen.xy, 0.0)
    i, j = np.unravel_index(np.argmax(act), act.shape)
    assert (i - 5, j - 5) == (2, -1)


def test_nothing_to_match_gives_none():
    module = GridModule()
    module.load(PlaceCell(0, np.array([0]), np.array([[1.0, 0.0]])))
    assert module.localise(np.array([1]), np.array([[1.0, 0.0]]), np.zeros(1), np.zeros(1, int),
                           np.zeros(2), None) is None  # fmt: skip


@pytest.mark.parametrize(
    "kwargs",
    [{"size": 10}, {"spacing": 0.0}, {"alpha_prime": -1.0}, {"tracking_radius": 0},
     {"kernel": "gpu"}, {"refine_levels": ((1.0, 0.0, 0.1, 0.01),)}],
)  # fmt: skip
def test_bad_module_parameters_are_named(kwargs):
    with pytest.raises(ParameterError, match=next(iter(kwargs))):
        GridModuleParams(**kwargs)
