"""Scenario files: a block world, the agent, a scripted route and named variants (TOML).

The format is a contract, documented in docs/scenarios.md:

    name = "loop"
    description = "..."
    [world]
    layout = \"\"\"...\"\"\"       # '#' green, 'R' red, 'B' blue, 'Y' yellow, '.' or ' ' free
    [agent]
    start = [x, y, heading_deg]
    speed = 0.05                 # BU per step
    turn_rate = 5.0              # degrees per step
    radius = 0.2                 # BU
    [route]
    waypoints = [[x, y], ...]
    [variants.NAME]
    layout = \"\"\"...\"\"\"       # same size as the main layout

A scenario is named by a bundled name (``loop``), a path to a ``.toml`` file, either followed by
``:VARIANT``, or a generated world ``generate:KIND:SEED[:WxH]`` (``predinav.sim.generate``).
Every problem raises ScenarioError naming the file and the problem.
"""

from __future__ import annotations

import math
import reprlib
import tomllib
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from predinav.errors import ScenarioError
from predinav.sim.agent import Pose, route_steps
from predinav.sim.world import LAYOUT_CODES, World

DEFAULT_SPEED = 0.05
DEFAULT_TURN_RATE_DEG = 5.0
DEFAULT_RADIUS = 0.2

_TOP_KEYS = {"name", "description", "world", "agent", "route", "variants"}
_WORLD_KEYS = {"layout"}
_AGENT_KEYS = {"start", "speed", "turn_rate", "radius"}
_ROUTE_KEYS = {"waypoints"}
_VARIANT_KEYS = {"layout", "description"}

MAX_NAME_LENGTH = 100
"""The longest scenario or variant name (characters): names are printed in lists and titles."""

MAX_DESCRIPTION_LENGTH = 1000
"""The longest description (characters)."""

MAX_ROUTE_STEPS = 100_000_000
"""The most steps a scenario's route may need at its speed and turn rate (``route_steps``):
about a day of stepping at 1,300 steps per second; a tiny speed or turn rate beyond it is an
error, not a run that never ends."""

_SHOW = reprlib.Repr()
_SHOW.maxstring = _SHOW.maxother = _SHOW.maxlong = 40
_SHOW.maxlist = _SHOW.maxdict = 4
_SHOW.maxlevel = 2


def _show(value: Any) -> str:
    """A short one-line repr for messages: long strings, huge numbers and deep lists cut."""
    return _SHOW.repr(value)


@dataclass(frozen=True, eq=False)
class Scenario:
    """A loaded scenario: the world, the agent's start and motion limits, the scripted route.

    ``turn_rate`` is in radians per step (the file gives degrees). ``variant`` is the name of the
    variant in use ("" for the main layout); ``variant_names`` those the file defines.
    """

    name: str
    description: str
    world: World
    start: Pose
    speed: float
    turn_rate: float
    radius: float
    waypoints: np.ndarray
    variant_names: tuple[str, ...]
    source: str
    variant: str = ""
    _variant_worlds: dict[str, World] = field(default_factory=dict, repr=False)
    _variant_descriptions: dict[str, str] = field(default_factory=dict, repr=False)

    @property
    def label(self) -> str:
        """``name`` or ``name:variant``."""
        return f"{self.name}:{self.variant}" if self.variant else self.name

    def with_variant(self, name: str) -> Scenario:
        """The same scenario with the layout of variant ``name``."""
        if name not in self._variant_worlds:
            known = ", ".join(self.variant_names) or "none"
            raise ScenarioError(
                f"{self.source}: unknown variant {_show(name)} of scenario {self.name!r} "
                f"(variants: {known})"
            )
        world = self._variant_worlds[name]
        _check_placements(
            self.source, world, self.start, self.waypoints, self.radius, f"variant {name!r}"
        )
        description = self._variant_descriptions.get(name) or self.description
        return replace(self, world=world, variant=name, description=description)


def bundled_dir() -> Path:
    """The folder of the bundled scenario files."""
    return Path(str(resources.files("predinav.sim").joinpath("scenarios")))


def _bundled_files() -> dict[str, Path]:
    return {p.stem: p for p in sorted(bundled_dir().glob("*.toml"))}


def list_scenarios() -> list[tuple[str, str]]:
    """The bundled scenarios: (name, description) sorted by name."""
    out = []
    for name, path in _bundled_files().items():
        with path.open("rb") as fh:
            data = tomllib.load(fh)
        out.append((name, str(data.get("description", ""))))
    return out


def _is_file(path: str | Path) -> bool:
    """``Path.is_file`` that is False, not an OSError, for a name the system refuses (too long)."""
    try:
        return Path(path).is_file()
    except OSError:
        return False


def load_scenario(spec: str) -> Scenario:
    """Load a scenario by bundled name, ``.toml`` path, either with ``:variant``, or a
    generated world named ``generate:KIND:SEED[:WxH]``."""
    spec = str(spec)
    if spec.startswith("generate:") and not Path(spec).is_file():
        from predinav.sim.generate import generated_source

        return parse_scenario(tomllib.loads(generated_source(spec)), spec)
    base, variant = spec, None
    if ":" in spec and not _is_file(spec):
        head, _, tail = spec.rpartition(":")
        # a Windows drive letter ("C:\\...") is not a variant separator
        if head and not (len(head) == 1 and tail.startswith(("\\", "/"))):
            base, variant = head, tail
    bundled = _bundled_files()
    if base in bundled:
        path = bundled[base]
    else:
        path = Path(base)
        if not _is_file(path):
            names = ", ".join(bundled) or "none"
            raise ScenarioError(
                f"scenario {_show(base)} is neither a bundled scenario ({names}) nor a .toml file"
            )
    scenario = load_scenario_file(path)
    if variant is not None:
        if not variant:
            raise ScenarioError(f"{path}: empty variant name in {_show(spec)}")
        scenario = scenario.with_variant(variant)
    return scenario


def load_scenario_file(path: str | Path) -> Scenario:
    """Read and validate one scenario file (main layout)."""
    path = Path(path)
    src = str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{src}: cannot read the scenario file: {exc.strerror}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError:
        raise ScenarioError(f"{src}: the scenario file is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{src}: invalid TOML: {exc}") from None
    except RecursionError:
        raise ScenarioError(f"{src}: invalid TOML: arrays or tables nested too deeply") from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ScenarioError(f"{src}: invalid TOML: {exc}".split(";")[0]) from None
    return parse_scenario(data, src)


def _fail(src: str, msg: str) -> ScenarioError:
    return ScenarioError(f"{src}: {msg}")


def _check_keys(src: str, table: dict[str, Any], allowed: set[str], where: str) -> None:
    extra = sorted(set(table) - allowed)
    if extra:
        shown = ", ".join(k if k.isidentifier() and len(k) <= 40 else _show(k) for k in extra[:5])
        more = f" and {len(extra) - 5} more" if len(extra) > 5 else ""
        raise _fail(
            src,
            f"unknown key(s) {shown}{more} in {where} (allowed: {', '.join(sorted(allowed))})",
        )


def _table(src: str, data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    if key not in data:
        raise _fail(src, f"missing [{key}] table{where}")
    value = data[key]
    if not isinstance(value, dict):
        raise _fail(src, f"'{key}' must be a table ([{key}]), got {type(value).__name__}")
    return value


def _number(src: str, value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise _fail(src, f"{where} must be a number, got {_show(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise _fail(src, f"{where} is too large for a number, got {_show(value)}") from None
    if not math.isfinite(v):
        raise _fail(src, f"{where} must be finite, got {_show(value)}")
    return v


def _positive(src: str, table: dict[str, Any], key: str, default: float, where: str) -> float:
    v = _number(src, table.get(key, default), f"{where}.{key}")
    if not v > 0:
        raise _fail(src, f"{where}.{key} must be > 0, got {v:g}")
    return v


def parse_layout(src: str, text: Any, where: str) -> World:
    """A layout string (north row first) into a World; errors name the row and column."""
    if not isinstance(text, str):
        raise _fail(src, f"{where}.layout must be a string, got {type(text).__name__}")
    lines = text.replace("\r\n", "\n").split("\n")
    while lines and lines[0] == "":
        lines.pop(0)
    while lines and lines[-1] == "":
        lines.pop()
    if not lines:
        raise _fail(src, f"{where}.layout is empty")
    for i, line in enumerate(lines, start=1):
        if len(line) != len(lines[0]):
            raise _fail(
                src,
                f"{where}.layout rows have unequal lengths: row {i} (from the top) has "
                f"{len(line)} characters, row 1 has {len(lines[0])}",
            )
        for j, ch in enumerate(line, start=1):
            if ch not in LAYOUT_CODES:
                raise _fail(
                    src,
                    f"{where}.layout has an unknown character {ch!r} at row {i} (from the top), "
                    f"column {j}; use '#' green, 'R' red, 'B' blue, 'Y' yellow, '.' or ' ' free",
                )
    return World.from_rows(lines)


def _point(src: str, value: Any, n: int, where: str) -> list[float]:
    if not isinstance(value, list) or len(value) != n:
        raise _fail(src, f"{where} must be a list of {n} numbers, got {_show(value)}")
    return [_number(src, v, f"{where}[{k}]") for k, v in enumerate(value)]


def _check_placements(
    src: str, world: World, start: Pose, waypoints: np.ndarray, radius: float, where: str
) -> None:
    """Start and waypoints free, every leg free for the disc: time linear in the route."""
    if not world.is_free(start.x, start.y, radius):
        raise _fail(
            src,
            f"agent.start ({start.x:g}, {start.y:g}) is inside a block or closer than the radius "
            f"{radius:g} BU to one (or outside the {world.width}x{world.height} world) in {where}",
        )
    bad_point = next(
        (k for k, (x, y) in enumerate(waypoints) if not world.is_free(x, y, radius)), None
    )
    points = np.vstack([[start.x, start.y], waypoints])
    if bad_point is not None:
        points = points[: bad_point + 1]  # the legs before the first bad waypoint
    blocked = world.first_blocked_leg(points, radius)
    if blocked is not None:
        k, at = blocked
        x, y = waypoints[k]
        frm = "agent.start" if k == 0 else f"route.waypoints[{k - 1}]"
        raise _fail(
            src,
            f"the route from {frm} to route.waypoints[{k}] ({x:g}, {y:g}) is blocked near "
            f"({at[0]:.2f}, {at[1]:.2f}) for an agent of radius {radius:g} in {where}",
        )
    if bad_point is not None:
        x, y = waypoints[bad_point]
        raise _fail(
            src,
            f"route.waypoints[{bad_point}] ({x:g}, {y:g}) is inside a block or closer than the "
            f"radius {radius:g} BU to one (or outside the {world.width}x{world.height} world) "
            f"in {where}",
        )


def _name(src: str, value: Any, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise _fail(src, f"missing '{where}' (a non-empty string)")
    if len(value) > MAX_NAME_LENGTH:
        raise _fail(src, f"{where} is {len(value)} characters long (at most {MAX_NAME_LENGTH})")
    if not value.isprintable():
        raise _fail(src, f"{where} {_show(value)} must be printable (no line breaks or tabs)")
    if ":" in value:
        raise _fail(src, f"{where} {_show(value)} must not contain ':' (it separates variants)")
    return value


def _description(src: str, value: Any, where: str) -> str:
    if not isinstance(value, str):
        raise _fail(src, f"'{where}' must be a string")
    if len(value) > MAX_DESCRIPTION_LENGTH:
        raise _fail(
            src, f"{where} is {len(value)} characters long (at most {MAX_DESCRIPTION_LENGTH})"
        )
    return value


def _check_route_length(
    src: str, start: Pose, waypoints: np.ndarray, speed: float, turn_rate: float
) -> None:
    need = route_steps(start, waypoints, speed, turn_rate)
    if need > MAX_ROUTE_STEPS:
        raise _fail(
            src,
            f"the route needs {need:.3g} steps at agent.speed {speed:g} BU and agent.turn_rate "
            f"{math.degrees(turn_rate):g} deg per step, more than {MAX_ROUTE_STEPS:,}: raise "
            "the speed or the turn rate",
        )


def parse_scenario(data: dict[str, Any], src: str = "<scenario>") -> Scenario:
    """Validate a parsed TOML document and build the Scenario (main layout)."""
    _check_keys(src, data, _TOP_KEYS, "the top level")
    name = _name(src, data.get("name"), "name")
    description = _description(src, data.get("description", ""), "description")

    world_t = _table(src, data, "world", "")
    _check_keys(src, world_t, _WORLD_KEYS, "[world]")
    if "layout" not in world_t:
        raise _fail(src, "missing world.layout")
    world = parse_layout(src, world_t["layout"], "world")

    agent_t = _table(src, data, "agent", "")
    _check_keys(src, agent_t, _AGENT_KEYS, "[agent]")
    if "start" not in agent_t:
        raise _fail(src, "missing agent.start ([x, y, heading_deg])")
    sx, sy, sh = _point(src, agent_t["start"], 3, "agent.start")
    start = Pose(sx, sy, math.radians(sh))
    speed = _positive(src, agent_t, "speed", DEFAULT_SPEED, "agent")
    turn_rate = math.radians(_positive(src, agent_t, "turn_rate", DEFAULT_TURN_RATE_DEG, "agent"))
    radius = _number(src, agent_t.get("radius", DEFAULT_RADIUS), "agent.radius")
    if not 0 <= radius < 0.5:
        raise _fail(src, f"agent.radius must be in [0, 0.5) BU, got {radius:g}")

    route_t = _table(src, data, "route", "")
    _check_keys(src, route_t, _ROUTE_KEYS, "[route]")
    if "waypoints" not in route_t:
        raise _fail(src, "missing route.waypoints ([[x, y], ...])")
    wps = route_t["waypoints"]
    if not isinstance(wps, list) or not wps:
        raise _fail(src, "route.waypoints must be a non-empty list of [x, y] points")
    waypoints = np.array(
        [_point(src, w, 2, f"route.waypoints[{k}]") for k, w in enumerate(wps)], dtype=np.float64
    )
    waypoints.flags.writeable = False
    _check_route_length(src, start, waypoints, speed, turn_rate)
    _check_placements(src, world, start, waypoints, radius, "the main layout")

    variants_t = data.get("variants", {})
    if not isinstance(variants_t, dict):
        raise _fail(src, "'variants' must be a table of [variants.NAME] tables")
    worlds: dict[str, World] = {}
    descriptions: dict[str, str] = {}
    for vname, vt in variants_t.items():
        _name(src, vname, "variant name")
        where = f"variants.{vname}"
        if not isinstance(vt, dict):
            raise _fail(src, f"{where} must be a table with a layout")
        _check_keys(src, vt, _VARIANT_KEYS, f"[{where}]")
        if "layout" not in vt:
            raise _fail(src, f"missing {where}.layout")
        vworld = parse_layout(src, vt["layout"], where)
        if vworld.grid.shape != world.grid.shape:
            raise _fail(
                src,
                f"{where}.layout is {vworld.width}x{vworld.height} but the main layout is "
                f"{world.width}x{world.height}: a variant must have the same size",
            )
        vdesc = _description(src, vt.get("description", ""), f"{where}.description")
        worlds[vname] = vworld
        descriptions[vname] = vdesc
    return Scenario(
        name=name,
        description=description,
        world=world,
        start=start,
        speed=speed,
        turn_rate=turn_rate,
        radius=radius,
        waypoints=waypoints,
        variant_names=tuple(worlds),
        source=src,
        _variant_worlds=worlds,
        _variant_descriptions=descriptions,
    )
