"""The kidnap experiment: its record is consistent, deterministic, and its CLI writes both files."""

import json

from predinav.cli import main
from predinav.experiments.kidnap import KidnapConfig, run_kidnap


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
