"""Fuzz the scenario loader: random text, random values in every field of a valid scenario,
byte mutations of the bundled files."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest
from fuzz_common import FUZZ, assert_one_line
from hypothesis import given
from hypothesis import strategies as st

from predinav.errors import ScenarioError
from predinav.sim import Scenario
from predinav.sim.scenario import bundled_dir, load_scenario_file

LOOP = (bundled_dir() / "loop.toml").read_bytes()

VALID = """name = {name}
description = {description}
[world]
layout = {layout}
[agent]
start = {start}
speed = {speed}
turn_rate = {turn_rate}
radius = {radius}
[route]
waypoints = {waypoints}
"""
DEFAULTS = {
    "name": '"box"', "description": '"a box"',
    "layout": '"""\n#######\n#.....#\n#..R..#\n#.....#\n#######\n"""',
    "start": "[1.5, 1.5, 0.0]", "speed": "0.05", "turn_rate": "5.0", "radius": "0.2",
    "waypoints": "[[4.5, 1.5], [4.5, 3.5]]",
}  # fmt: skip

numbers = st.one_of(
    st.integers(-(10**30), 10**30).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(
        lambda v: {"nan": "nan", "inf": "inf", "-inf": "-inf"}.get(repr(v), repr(v))
    ),
    st.sampled_from(["1e-9", "1e-300", "1" + "0" * 400, "9" * 5000, "0", "-0.0", "true"]),
)
toml_values = st.recursive(
    st.one_of(
        numbers,
        st.text(max_size=30).map(
            lambda s: '"' + s.encode("unicode_escape").decode("ascii").replace('"', '\\\\"') + '"'
        ),
    ),
    lambda inner: st.lists(inner, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
    max_leaves=12,
)
layouts = st.lists(st.text(alphabet="#.RBY xQ", min_size=0, max_size=12), max_size=8).map(
    lambda rows: '"""\n' + "\n".join(rows) + '\n"""'
)


def _check(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "s.toml"
        path.write_bytes(data)
        try:
            scenario = load_scenario_file(path)
        except ScenarioError as exc:
            assert_one_line(exc)
        except RecursionError:  # pragma: no cover - the contract says never
            pytest.fail("RecursionError escaped")
        else:
            assert isinstance(scenario, Scenario)
            assert scenario.speed > 0 and scenario.turn_rate > 0
            assert 0 <= scenario.radius < 0.5 and len(scenario.waypoints) >= 1
        assert path.read_bytes() == data


@FUZZ
@given(st.binary(max_size=2000))
def test_random_bytes(data):
    _check(data)


@FUZZ
@given(st.dictionaries(st.sampled_from(sorted(DEFAULTS)), st.one_of(toml_values, layouts),
                       max_size=4),
       st.lists(st.tuples(st.sampled_from(["world", "agent", "route", "top"]),
                          st.text(alphabet="abcdefghijklmnopqrstuvwxyz_", min_size=1,
                                  max_size=8), toml_values), max_size=2))  # fmt: skip
def test_random_field_values(fields, extra):
    values = dict(DEFAULTS, **fields)
    text = VALID.format(**values)
    for table, key, value in extra:
        if table == "top":
            text = f"{key} = {value}\n" + text
        else:
            text = text.replace(f"[{table}]\n", f"[{table}]\n{key} = {value}\n", 1)
    _check(text.encode("utf-8"))


@FUZZ
@given(st.lists(st.tuples(st.integers(0, len(LOOP) - 1), st.integers(0, 255)), min_size=1,
                max_size=8), st.integers(0, len(LOOP)))  # fmt: skip
def test_mutated_bundled_file(flips, cut):
    data = bytearray(LOOP)
    for pos, value in flips:
        data[pos] = value
    _check(bytes(data[: max(cut, len(data) // 2)]))
