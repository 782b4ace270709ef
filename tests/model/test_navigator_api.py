"""The model's API without work-arounds: matching another place cell leaves the module's state
alone, runtime switches are the Navigator's own, the distance limits' former names still work."""

from dataclasses import replace

import numpy as np
import pytest
from model_synth import observe, scattered_cues

from predinav import Context
from predinav.model.grid_module import GridModule
from predinav.model.head_direction import HeadDirectionCells
from predinav.model.navigator import Event, Navigator
from predinav.model.params import NavigatorParams, ParameterError, PlaceCellParams
from predinav.model.place_cell import PlaceCell
from predinav.store import params_json

HD = HeadDirectionCells()


def test_localise_in_another_place_cell_equals_loading_it_and_keeps_the_loaded_one() -> None:
    types, xy = scattered_cues(np.random.default_rng(5), n=100, size=8.0, n_types=3)
    a = observe(types, xy, (0.0, 0.0, 0.0))
    b = observe(types, xy, (1.2, -0.6, 0.3))
    pa, pb = PlaceCell(0, a.types, a.xy), PlaceCell(1, b.types, b.xy)
    seen = observe(types, xy, (0.9, -0.4, 0.25))
    args = (seen.types, seen.xy, HD.angles, np.arange(360), np.zeros(2), None)

    swapped = GridModule()
    swapped.load(pb)
    expected = swapped.localise(*args)

    module = GridModule()
    module.load(pa)
    got = module.localise(*args, place_cell=pb)
    assert module.place_cell is pa  # nothing to restore: nothing was swapped
    assert got.place_cell == 1 and expected.place_cell == 1
    np.testing.assert_array_equal(got.position, expected.position)
    assert got.heading == expected.heading and got.score == expected.score
    # the match in the loaded place cell is unchanged by the look at the other one
    fresh = GridModule()
    fresh.load(pa)
    np.testing.assert_array_equal(module.localise(*args).position, fresh.localise(*args).position)


def test_a_failing_match_in_another_place_cell_cannot_leave_it_loaded() -> None:
    """The scorer of one place cell raises: the module still has its own place cell loaded."""
    from predinav.model import kernels

    def factory(t, xy, alpha):
        if len(t) == 1:
            raise RuntimeError("scorer failed")
        return kernels.make_grid_scorer("reference", t, xy, alpha)

    module = GridModule(scorer_factory=factory)
    pa = PlaceCell(0, np.zeros(3, np.int8), np.array([[1.0, 0.0], [0.0, 1.0], [2.0, 2.0]]))
    module.load(pa)
    broken = PlaceCell(1, np.zeros(1, np.int8), np.zeros((1, 2)))
    obs = (np.zeros(3, np.int8), pa.xy.copy(), HD.angles[:3], np.arange(3), np.zeros(2), None)
    with pytest.raises(RuntimeError, match="scorer failed"):
        module.localise(*obs, place_cell=broken)
    assert module.place_cell is pa
    assert module.localise(*obs).place_cell == 0


def test_runtime_switches_leave_the_parameters_alone() -> None:
    nav = Navigator()
    before = nav.params
    nav.context_update = False
    nav.recognition = False
    assert nav.params is before  # construction-only
    assert nav.params.place_cell.context_update and nav.params.graph.recognition
    assert not nav.context_update and not nav.recognition
    with pytest.raises(ParameterError, match="context_update"):
        nav.context_update = "no"  # a truthy string must not switch it on


def test_context_update_switch_stops_cues_joining_the_place_cell() -> None:
    rng = np.random.default_rng(2)
    types, xy = scattered_cues(rng, n=60, size=6.0, n_types=3)
    for update in (True, False):
        nav = Navigator()
        nav.context_update = update
        nav.step(observe(types, xy, (0.0, 0.0, 0.0)))
        n0 = len(nav.active_place_cell)
        # a view from nearby that also shows cues the first one did not (they were behind)
        for k in range(1, 31):  # turning 3 degrees a step, within the tracking window
            est = nav.step(observe(types, xy, (0.0, 0.0, np.deg2rad(3.0) * k)))
            assert Event.NO_ESTIMATE not in est.events
        grown = len(nav.graph[0]) > n0
        assert grown is update


def test_former_names_of_the_distance_limits_still_work_with_a_warning() -> None:
    with pytest.warns(DeprecationWarning, match="max_match_distance"):
        p = NavigatorParams(match_max_distance=6.0)
    assert p.max_match_distance == 6.0
    with pytest.warns(DeprecationWarning, match="max_update_distance"):
        assert PlaceCellParams(update_max_distance=5.0).max_update_distance == 5.0
    with pytest.warns(DeprecationWarning):
        assert p.match_max_distance == 6.0
    with pytest.raises(ParameterError, match="not both"):
        NavigatorParams(match_max_distance=6.0, max_match_distance=6.0)
    assert replace(p, max_match_distance=7.0).max_match_distance == 7.0


def test_parameters_saved_under_the_former_names_load() -> None:
    data = params_json.to_jsonable(NavigatorParams(max_match_distance=4.0))
    data["match_max_distance"] = data.pop("max_match_distance")
    data["place_cell"]["update_max_distance"] = data["place_cell"].pop("max_update_distance")
    loaded = params_json.from_jsonable(NavigatorParams, data)
    assert loaded == NavigatorParams(max_match_distance=4.0)


def test_head_direction_activity_is_computed_once_per_step_and_writes_nothing() -> None:
    types, xy = scattered_cues(np.random.default_rng(4), n=50, size=6.0, n_types=3)
    nav = Navigator()
    nav.step(observe(types, xy, (0.0, 0.0, 0.0)))
    nav.step(observe(types, xy, (0.05, 0.0, 0.02)))
    recorded = nav.head_direction.activity.copy()
    first = nav.head_direction_activity
    kept = first.copy()
    assert first.shape == (360,)
    np.testing.assert_array_equal(nav.head_direction.activity, recorded)  # no state written
    first[:] = -1.0  # a copy: the caller cannot change the cache
    np.testing.assert_array_equal(nav.head_direction_activity, kept)
    assert np.all(nav.head_direction_activity >= 0)
    # the maximum is at the estimated heading (within the 1 degree resolution)
    best = HD.angles[int(np.argmax(nav.head_direction_activity))]
    assert abs(np.angle(np.exp(1j * (best - nav.heading)))) <= np.deg2rad(1.0) + 1e-9


def test_a_context_of_the_wrong_kind_is_refused() -> None:
    with pytest.raises(Exception, match="Context"):
        Navigator().step([1, 2, 3])  # type: ignore[arg-type]
    assert Navigator().step(Context.empty()).events == (Event.NO_ESTIMATE,)
