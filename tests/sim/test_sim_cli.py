"""The command line: predinav scenarios, predinav render, clean errors, --help everywhere."""

import pytest

from predinav.cli import main

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def test_scenarios_lists_the_bundled_scenarios(capsys):
    assert main(["scenarios"]) == 0
    out = capsys.readouterr().out
    lines = out.strip().splitlines()
    assert [line.split()[0] for line in lines] == ["arena", "corridor", "loop", "redundant"]
    assert "32x22 BU" in out and "modified, shortcut" in out


def test_render_writes_a_png(tmp_path, capsys):
    out = tmp_path / "x.png"
    assert main(["render", "loop", "--out", str(out)]) == 0
    data = out.read_bytes()
    assert data.startswith(PNG_SIGNATURE) and len(data) > 20_000
    assert str(out) in capsys.readouterr().out


def test_render_at_a_pose_of_a_variant(tmp_path):
    out = tmp_path / "y.png"
    assert main(["render", "loop:shortcut", "--pose", "9.5", "19", "-90", "--out", str(out)]) == 0
    assert out.read_bytes().startswith(PNG_SIGNATURE)


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["render", "no/such/file.toml"], "neither a bundled scenario"),
        (["render", "loop:nope"], "unknown variant 'nope'"),
        (["render", "loop", "--pose", "0.1", "0.1", "0"], "--pose (0.1, 0.1)"),
        (["render", "loop", "--out", "picture.jpg"], "PNG"),
    ],
)
def test_bad_input_is_one_line_and_exit_1(capsys, argv, expected):
    assert main(argv) == 1
    captured = capsys.readouterr()
    err = captured.err.strip()
    assert err.startswith("predinav: error:") and expected in err
    assert "\n" not in err and "Traceback" not in captured.err + captured.out


def test_bad_scenario_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\n[world\n')
    assert main(["render", str(bad), "--out", str(tmp_path / "z.png")]) == 1
    err = capsys.readouterr().err.strip()
    assert str(bad) in err and "line 2" in err and "\n" not in err


@pytest.mark.parametrize("command", ["scenarios", "render"])
def test_help_on_every_command(capsys, command):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: predinav " + command)


def test_cli_noise_defaults_are_the_simulators():
    from predinav.commands import _args
    from predinav.sim import VisionParams

    assert _args.ANGLE_NOISE_DEG == VisionParams().angle_noise_deg
    assert _args.DEPTH_NOISE == VisionParams().depth_noise


def test_experiment_noise_defaults_are_the_simulators():
    from predinav.experiments.common import ExperimentConfig
    from predinav.sim import VisionParams

    assert ExperimentConfig().angle_noise_deg == VisionParams().angle_noise_deg
    assert ExperimentConfig().depth_noise == VisionParams().depth_noise
