"""The kidnap experiment: its record is consistent, deterministic, and its CLI writes both files."""

import json

import numpy as np
import pytest

from predinav.cli import main
from predinav.experiments.kidnap import KidnapConfig, run_kidnap
from predinav.model.params import ParameterError


def test_kidnap_summary_agrees_with_its_kidnaps_and_repeats_exactly():
    config = KidnapConfig(scenario="corridor", runs=1, kidnaps=3, steps_after=80)
    a = run_kidnap(config).to_dict()
    b = run_kidnap(config).to_dict()
    assert a == b  # same seed, same run
    ks, s = a["kidnaps"], a["summary"]
    assert len(ks) == s["kidnaps"] == 3
    assert s["lost"] == sum(k["steps_to_lost"] is not None for k in ks)
    found = [k for k in ks if k["steps_to_relocalised"] is not None]
    assert s["relocalised"] == len(found)
    assert s["wrong_relocalisations"] == sum(k["right_place"] is False for k in found)
    for k in ks:
        assert 0 <= (k["steps_to_lost"] if k["steps_to_lost"] is not None else 0) <= 80
        if k["steps_to_relocalised"] is None:
            assert k["right_place"] is None
        else:
            assert k["right_place"] == (k["relocalised_error_bu"] <= 1.0)
    # a different seed puts the agent down elsewhere
    other = run_kidnap(KidnapConfig(scenario="corridor", runs=1, seed=1, kidnaps=3,
                                    steps_after=80)).to_dict()  # fmt: skip
    assert [k["pose"] for k in other["kidnaps"]] != [k["pose"] for k in ks]


def test_kidnap_command_writes_json_and_figure(tmp_path):
    args = ["experiment", "kidnap", "--scenario", "corridor", "--runs", "1", "--kidnaps", "2",
            "--steps-after", "40", "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    data = json.loads((tmp_path / "kidnap.json").read_text())
    assert data["experiment"] == "kidnap" and len(data["kidnaps"]) == 2
    assert (tmp_path / "kidnap.png").stat().st_size > 10_000


def test_kidnap_with_odometry_gives_the_model_the_measurements_and_records_them():
    from predinav.sim.odometry import OdometryParams

    base = dict(scenario="corridor", runs=1, kidnaps=2, steps_after=60)
    vision_run = run_kidnap(KidnapConfig(**base))
    vision = vision_run.to_dict()
    config = KidnapConfig(**base, odometry=OdometryParams.defaults("wheel"))
    fused_run = run_kidnap(config)
    fused = fused_run.to_dict()
    assert fused == run_kidnap(config).to_dict()  # the odometry's stream is seeded too
    assert vision["odometry"] is None
    assert fused["odometry"] == OdometryParams.defaults("wheel").to_dict()
    # the kidnap poses come from their own stream: the same with and without odometry
    assert [k["pose"] for k in fused["kidnaps"]] == [k["pose"] for k in vision["kidnaps"]]
    # the model used the measurements: its estimates after the kidnaps are not vision's
    a, b = fused_run.traces[0], vision_run.traces[0]
    assert np.array_equal(a["truth"], b["truth"], equal_nan=True)  # the same drive
    assert not np.array_equal(a["estimate"], b["estimate"], equal_nan=True)


def test_kidnap_command_takes_odometry_but_no_dark_stretch(tmp_path, capsys):
    from cli_errors import one_line_error

    args = ["experiment", "kidnap", "--scenario", "corridor", "--runs", "1", "--kidnaps", "1",
            "--steps-after", "30", "--odometry", "imu", "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    data = json.loads((tmp_path / "kidnap.json").read_text())
    assert data["odometry"]["kind"] == "imu"
    capsys.readouterr()
    one_line_error(capsys, [*args, "--blind-from", "5", "--blind-steps", "5"], "--blind-from")
    one_line_error(capsys, ["experiment", "kidnap", "--odometry", "imu", "--odometry-noise",
                            "scale=0.1"], "scale", "imu")  # fmt: skip


def test_a_kidnapped_agent_rejoins_ahead_along_the_route_or_at_the_nearest_waypoint():
    from predinav.experiments.kidnap import _rejoin_waypoint

    # a square driven counter-clockwise from (0, 0): waypoints (10, 0), (10, 10), (0, 10), (0, 0)
    route = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 10.0], [0.0, 0.0]])
    # a quarter along the first leg: the start is nearer, but the leg goes on to (10, 0)
    assert _rejoin_waypoint(route, 2.5, 0.5, "ahead") == 0
    assert _rejoin_waypoint(route, 2.5, 0.5, "nearest") == 3  # (0, 0), behind it
    # beside the third leg (y = 10, driven westward), nearer its start (10, 10)
    assert _rejoin_waypoint(route, 8.0, 9.5, "ahead") == 2  # on to (0, 10)
    assert _rejoin_waypoint(route, 8.0, 9.5, "nearest") == 1
    with pytest.raises(ParameterError, match="rejoin"):
        KidnapConfig(rejoin="behind")


def test_kidnap_command_records_how_the_agent_rejoins(tmp_path):
    args = ["experiment", "kidnap", "--scenario", "corridor", "--runs", "1", "--kidnaps", "1",
            "--steps-after", "20", "--rejoin", "nearest", "--out", str(tmp_path)]  # fmt: skip
    assert main(args) == 0
    assert json.loads((tmp_path / "kidnap.json").read_text())["rejoin"] == "nearest"
