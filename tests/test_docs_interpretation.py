"""``docs/interpretation.md`` quotes the parameters' defaults: every quoted default is the code's.

The page quotes defaults inline (``Class.field = value``, or ``field = value`` for a field that
only one of the parameter classes has, or on which all that have it agree) and in two tables
(``VisionParams`` under "The visual system", ``GridModuleParams`` under "Grid cells"); the
table of cue types gives each ``CueType``'s value.
"""

from __future__ import annotations

import ast
import dataclasses
import math
import re
from pathlib import Path

import pytest

from predinav import CueType
from predinav.model.params import (
    GraphParams,
    GridModuleParams,
    HeadDirectionParams,
    NavigatorParams,
    PlaceCellParams,
    RelocalisationParams,
)
from predinav.perception import CueParams
from predinav.sim import VisionParams
from predinav.tasks import TaskParams

DOC = Path(__file__).resolve().parents[1] / "docs" / "interpretation.md"
CLASSES = {
    cls.__name__: cls
    for cls in (
        HeadDirectionParams,
        PlaceCellParams,
        GridModuleParams,
        GraphParams,
        NavigatorParams,
        RelocalisationParams,
        VisionParams,
        CueParams,
        TaskParams,
    )
}
TABLES = {"The visual system": VisionParams, "Grid cells": GridModuleParams}
INLINE = re.compile(r"`(?:(\w+)\.)?(\w+) =\s+([^`]+)`")
ROW = re.compile(r"^\| `(\w+)` \| ([^|]+) \|")


def _default(cls: type, name: str) -> object:
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    if f.default is not dataclasses.MISSING:
        return f.default
    return f.default_factory()  # type: ignore[misc]


def _value(text: str) -> object:
    """A quoted value: a Python literal, with an optional unit (BU) after it."""
    return ast.literal_eval(re.sub(r"\s+BU$", "", " ".join(text.split())))


def _equal(a: object, b: object) -> bool:
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return a is b or a == b and type(a) is type(b)
    if isinstance(a, int | float) and isinstance(b, int | float):
        return math.isclose(a, b, rel_tol=0, abs_tol=1e-12)
    return a == b


def _inline_quotes() -> list[tuple[str | None, str, str]]:
    return INLINE.findall(DOC.read_text(encoding="utf-8"))


def _table_rows() -> list[tuple[str, str, str]]:
    rows, heading = [], ""
    for line in DOC.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            heading = line.lstrip("#").strip()
        elif (m := ROW.match(line)) and m.group(1) != "parameter":
            rows.append((heading, m.group(1), m.group(2).strip()))
    return rows


def test_the_page_quotes_defaults():
    # the checks below are not vacuous: the page quotes dozens of defaults, in both forms
    assert len(_inline_quotes()) >= 40
    assert sum(h in TABLES for h, _, _ in _table_rows()) >= 15


@pytest.mark.parametrize(("owner", "name", "text"), _inline_quotes())
def test_every_inline_default_is_the_codes(owner, name, text):
    value = _value(text)
    if owner:
        assert owner in CLASSES, f"{owner} is not a parameter class"
        owners = [CLASSES[owner]]
    else:
        owners = [c for c in CLASSES.values() if name in {f.name for f in dataclasses.fields(c)}]
        assert owners, f"no parameter class has a field {name}"
    for cls in owners:
        assert _equal(_default(cls, name), value), f"{cls.__name__}.{name}: the page says {text}"


@pytest.mark.parametrize(("heading", "name", "text"), _table_rows())
def test_every_table_default_is_the_codes(heading, name, text):
    if heading == "Cue types":
        assert CueType[name].value == int(text)
        return
    cls = TABLES[heading]
    assert _equal(_default(cls, name), _value(text)), f"{cls.__name__}.{name}: the page says {text}"
