"""Parameters to JSON and back: exact, strict about unknown fields, lenient about missing ones."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import replace

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    PlaceCellParams,
    RelocalisationParams,
)
from predinav.store import params_json

finite = st.floats(min_value=0.01, max_value=100.0, allow_nan=False)

modules = st.builds(
    GridModuleParams,
    size=st.sampled_from([5, 7, 11, 13]),
    spacing=finite,
    alpha_prime=finite,
    orientation_deg=st.floats(min_value=-180, max_value=180),
    refinement=st.booleans(),
    refine_levels=st.lists(st.tuples(finite, finite, finite, finite), max_size=3).map(tuple),
)
navigator_params = st.builds(
    NavigatorParams,
    head_direction=st.builds(
        HeadDirectionParams,
        n_cells=st.integers(4, 720),
        tracking_window_deg=st.floats(0, 180),
    ),
    place_cell=st.builds(
        PlaceCellParams,
        alpha=finite,
        context_update=st.booleans(),
        normalisation=st.sampled_from(["max_self", "geometric"]),
        max_cues=st.integers(1, 1000),
    ),
    grid_modules=st.lists(modules, min_size=1, max_size=3).map(tuple),
    graph=st.builds(
        GraphParams, recognition_threshold=st.floats(-1, 1), min_hops=st.integers(1, 9)
    ),
    max_cue_distance=st.none() | finite,
)


@settings(max_examples=60, deadline=None)
@given(navigator_params)
def test_navigator_params_round_trip_exactly(params):
    text = params_json.dumps(params)
    back = params_json.loads(NavigatorParams, text)
    assert back == params
    assert params_json.dumps(back) == text


def test_unknown_fields_fail_and_missing_ones_take_defaults():
    data = json.loads(params_json.dumps(NavigatorParams()))
    data["place_cell"]["alpah"] = 1.0
    with pytest.raises(params_json.ParamsJSONError, match=r"place_cell has unknown field.*alpah"):
        params_json.from_jsonable(NavigatorParams, data)
    data = json.loads(params_json.dumps(NavigatorParams()))
    del data["graph"]["min_hops"]
    assert params_json.from_jsonable(NavigatorParams, data) == NavigatorParams()


def test_parameters_saved_before_a_field_existed_keep_the_model_that_saved_them():
    """A map of an older predinav made no place cell after a turn, refined no frame and tracked
    in one window: its parameters, which lack those fields, load with them off, not with
    today's defaults."""
    data = json.loads(params_json.dumps(NavigatorParams()))
    del data["renew_turn_deg"]
    del data["graph"]["refine_steps"]
    del data["grid_modules"][0]["steady_radius"]
    del data["grid_modules"][0]["heading_weight"]
    for name in ("continuity_quality", "with_self_motion", "hold_ratio"):
        del data["relocalisation"][name]
    back = params_json.from_jsonable(NavigatorParams, data)
    assert back.renew_turn_deg is None and back.graph.refine_steps == 0
    # lost and found as it was: no continuity test, on with self-motion, every poor view a miss
    relocalisation = replace(
        RelocalisationParams(), continuity_quality=None, with_self_motion=True, hold_ratio=1.0
    )
    assert back == replace(
        NavigatorParams(), renew_turn_deg=None, graph=replace(GraphParams(), refine_steps=0),
        relocalisation=relocalisation,
        grid_modules=(replace(GridModuleParams(), steady_radius=None, heading_weight=0.0),),
    )  # fmt: skip


def test_wrong_types_are_named():
    data = json.loads(params_json.dumps(NavigatorParams()))
    data["head_direction"]["n_cells"] = "360"
    with pytest.raises(params_json.ParamsJSONError, match=r"head_direction\.n_cells"):
        params_json.from_jsonable(NavigatorParams, data)
    data = json.loads(params_json.dumps(NavigatorParams()))
    data["grid_modules"] = {}
    with pytest.raises(params_json.ParamsJSONError, match="grid_modules must be a list"):
        params_json.from_jsonable(NavigatorParams, data)
    assert dataclasses.is_dataclass(params_json.from_jsonable(NavigatorParams, {}))
