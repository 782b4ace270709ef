"""The sweep spec: a TOML file naming an experiment, scenarios, seeds and a grid of parameters.

```toml
experiment = "drift"
scenarios = ["loop", "worlds/my_world.toml", "generate:maze:0-9"]
seeds = "0-4"                          # or a list: [0, 1, 2]
max_steps = 2000                       # drift and track: stop each run there

[params]                               # the same for every run
"graph.recognition_threshold" = 0.2

[grid]                                 # every combination of these values
"grid_modules.0.spacing" = [0.2, 0.3, 0.5]
"vision.angle_noise_deg" = [0.5, 1.0]
```

Everything is checked when the spec is loaded, before anything runs: unknown keys, unknown
parameter paths, values of the wrong type, and each point's configuration (the parameter
dataclasses' own checks). Errors name the file, the key and, where found, its line.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import re
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from predinav.errors import PredinavError, SweepError
from predinav.sweep.experiments import EXPERIMENTS, NOT_YET_AVAILABLE, VISION_FIELDS
from predinav.sweep.paths import PathError, coerce, leaf_hint

GENERATED = re.compile(r"^generate:(?P<kind>[^:]+):(?P<seeds>.+)$")
"""``generate:KIND:SEED`` names one generated world; ``generate:KIND:FROM-TO`` several."""
SEED_RANGE = re.compile(r"^(?P<a>\d+)\s*-\s*(?P<b>\d+)$")

TOP_KEYS = {
    "experiment": "the experiment to run",
    "description": "one line about the sweep",
    "scenarios": "bundled names, paths or generate:KIND:FROM-TO",
    "seeds": "a list of seeds or FROM-TO",
    "max_steps": "drift and track: stop each run after this many steps",
    "motion": "track: sargolini (the real rat's path) or ratinabox (random foraging), or a list",
    "scans": "killian: use the first N scans",
    "retries": "Dask retries of a run whose worker raised outside the run",
    "params": "parameters fixed for every run",
    "grid": "parameters whose every combination is run",
}


@dataclass(frozen=True)
class Point:
    """One run of a sweep: the experiment, a scenario, a seed and the parameter overrides.

    Picklable and small: a worker rebuilds the configuration from it.
    """

    experiment: str
    scenario: str
    """As the spec names it (a path is resolved against the spec's folder)."""
    seed: int | None
    values: tuple[tuple[str, Any], ...]
    """Every override (fixed, then grid), by dotted path."""
    max_steps: int | None = None
    scans: int | None = None
    motion: str | None = None
    """track: how the agent moves (``predinav track --motion``)."""

    @property
    def id(self) -> str:
        """A stable name of the run: the same point in two sessions, or on two machines, has the
        same id (it is what resume compares)."""
        fields: dict[str, Any] = {
            "experiment": self.experiment,
            "scenario": self.scenario,
            "seed": self.seed,
            "values": sorted([p, v] for p, v in self.values),
            "max_steps": self.max_steps,
            "scans": self.scans,
        }
        if self.motion is not None:  # only track has one: the other ids stay as they were
            fields["motion"] = self.motion
        blob = json.dumps(fields, sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class SweepSpec:
    source: str
    experiment: str
    description: str
    scenarios: tuple[str, ...]
    seeds: tuple[int | None, ...]
    fixed: tuple[tuple[str, Any], ...]
    grid: tuple[tuple[str, tuple[Any, ...]], ...]
    max_steps: int | None
    scans: int | None
    retries: int
    motions: tuple[str, ...] = ()
    """track: each motion the runs are made with (``predinav track --motion``); empty for the
    other experiments."""

    @property
    def motion(self) -> str | None:
        """track's motion when the spec names one (None for the other experiments, and when it
        names several: ``motions``)."""
        return self.motions[0] if len(self.motions) == 1 else None

    @property
    def parameters(self) -> tuple[str, ...]:
        """The table's parameter columns: track's ``motion``, then the dotted paths (fixed,
        then grid)."""
        motion = ("motion",) if self.motions else ()
        return motion + tuple(p for p, _ in self.fixed) + tuple(p for p, _ in self.grid)

    @property
    def figures(self) -> tuple[str, ...]:
        return EXPERIMENTS[self.experiment].figures

    def points(self) -> list[Point]:
        """Every run, scenario by scenario, motion by motion, grid point by grid point, seed by
        seed."""
        axes = [values for _, values in self.grid]
        names = [p for p, _ in self.grid]
        out = []
        for scenario in self.scenarios:
            for motion in self.motions or (None,):
                for combo in itertools.product(*axes):
                    values = self.fixed + tuple(zip(names, combo, strict=True))
                    for seed in self.seeds:
                        out.append(
                            Point(self.experiment, scenario, seed, values, self.max_steps,
                                  self.scans, motion)  # fmt: skip
                        )
        return out


def _line_of(text: str, path: str) -> int | None:
    """The line (1-based) where ``path`` is set, if it can be found in the spec's text."""
    last = path.rsplit(".", 1)[-1]
    patterns = [re.escape(f'"{path}"'), re.escape(f"'{path}'"), re.escape(path), re.escape(last)]
    for pattern in patterns:
        for n, line in enumerate(text.splitlines(), 1):
            if re.search(rf"(^|[\s.\"']){pattern}[\"']?\s*=", line):
                return n
    return None


class _Reader:
    def __init__(self, source: str, text: str):
        self.source = source
        self.text = text

    def fail(self, key: str, message: str) -> SweepError:
        line = _line_of(self.text, key.partition(".")[2] or key) if key else None
        where = f"{self.source}" + (f", line {line}" if line else "")
        return SweepError(f"{where}: {key}: {message}" if key else f"{where}: {message}")


def _flatten(table: dict[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    """Nested TOML tables (``[grid.graph]`` or unquoted dotted keys) as dotted paths."""
    out = []
    for key, value in table.items():
        path = f"{prefix}{key}"
        if isinstance(value, dict):
            out += _flatten(value, path + ".")
        else:
            out.append((path, value))
    return out


def _hint(reader: _Reader, experiment: str, where: str, path: str) -> Any:
    exp = EXPERIMENTS[experiment]
    root, _, rest = path.partition(".")
    key = f"{where}.{path}"
    extra = exp.base_roots()
    try:
        if root in ("vision", "task"):
            if root not in extra:
                raise PathError(
                    f"{experiment} takes no {root}.* parameters"
                    + (" (it reads a laser log, not the simulator)" if experiment == "killian"
                       else "")
                )  # fmt: skip
            if root == "vision" and rest not in VISION_FIELDS:
                raise PathError(
                    "the experiments take the perception noise only: "
                    + ", ".join(f"vision.{f}" for f in VISION_FIELDS)
                )
            return leaf_hint(extra[root], rest)
        return leaf_hint(exp.base_model(), path)
    except PathError as exc:
        raise reader.fail(key, str(exc)) from None


def _int(reader: _Reader, data: dict, key: str, minimum: int) -> int | None:
    if key not in data:
        return None
    v = data[key]
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise reader.fail(key, f"must be an integer >= {minimum}, got {v!r}")
    return v


def _motions(reader: _Reader, data: dict, experiment: str) -> tuple[str, ...]:
    """track's motions, one or a list (default: the real rat's, as ``predinav track``); none
    for the other experiments."""
    from predinav.motion import MOTIONS

    if experiment != "track":
        if "motion" in data:
            raise reader.fail("motion", f"applies to track only, not {experiment}")
        return ()
    value = data.get("motion", "sargolini")
    motions = value if isinstance(value, list) else [value]
    if not motions:
        raise reader.fail("motion", "must name at least one motion, got []")
    for motion in motions:
        if motion not in MOTIONS:
            raise reader.fail("motion", f"must be one of {', '.join(MOTIONS)}, got {motion!r}")
    if len(set(motions)) != len(motions):
        raise reader.fail("motion", f"holds a motion twice: {value!r}")
    return tuple(motions)


def _seeds(reader: _Reader, value: Any) -> tuple[int, ...]:
    if isinstance(value, str):
        m = SEED_RANGE.match(value.strip())
        if not m or int(m["a"]) > int(m["b"]):
            raise reader.fail("seeds", f"a range must read FROM-TO with FROM <= TO, got {value!r}")
        return tuple(range(int(m["a"]), int(m["b"]) + 1))
    if (
        not isinstance(value, list)
        or not value
        or any(isinstance(s, bool) or not isinstance(s, int) or s < 0 for s in value)
    ):
        raise reader.fail("seeds", f"must be a non-empty list of integers >= 0, got {value!r}")
    if len(set(value)) != len(value):
        raise reader.fail("seeds", f"holds a seed twice: {value!r}")
    return tuple(value)


def expand_scenario(name: str) -> list[str]:
    """``generate:KIND:FROM-TO`` as one ``generate:KIND:SEED`` per seed; other names as they are.

    Raises ValueError for a malformed generated name."""
    m = GENERATED.match(name)
    if m is None:
        return [name]
    seeds = m["seeds"].strip()
    if seeds.isdigit():
        return [f"generate:{m['kind']}:{int(seeds)}"]
    r = SEED_RANGE.match(seeds)
    if r is None or int(r["a"]) > int(r["b"]):
        raise ValueError(
            f"a generated world reads generate:KIND:SEED or generate:KIND:FROM-TO "
            f"(FROM <= TO), got {name!r}"
        )
    return [f"generate:{m['kind']}:{s}" for s in range(int(r["a"]), int(r["b"]) + 1)]


def _resolve_path(name: str, folder: Path) -> str:
    """A relative ``.toml`` path (with or without ``:VARIANT``) taken from the spec's folder."""
    base, sep, variant = name, "", ""
    if ":" in name and not name.endswith(".toml"):
        base, sep, variant = name.rpartition(":")
    if base.endswith(".toml") and not Path(base).is_absolute():
        candidate = folder / base
        if candidate.is_file():
            return f"{candidate}{sep}{variant}"
    return name


def _scenarios(reader: _Reader, value: Any, folder: Path) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(s, str) for s in value):
        raise reader.fail("scenarios", f"must be a non-empty list of strings, got {value!r}")
    from predinav.sim import load_scenario

    out: list[str] = []
    for name in value:
        try:
            expanded = expand_scenario(name)
        except ValueError as exc:
            raise reader.fail("scenarios", str(exc)) from None
        if not GENERATED.match(name):
            resolved = _resolve_path(name, folder)
            try:
                load_scenario(resolved)
            except PredinavError as exc:
                raise reader.fail("scenarios", str(exc)) from None
            expanded = [resolved]
        for s in expanded:
            if s in out:
                raise reader.fail("scenarios", f"names {s!r} twice")
            out.append(s)
    return tuple(out)


def parse_spec(data: dict[str, Any], source: str = "<spec>", text: str = "") -> SweepSpec:
    """Check a spec's TOML data and build the sweep (``text``: the file, to find lines)."""
    reader = _Reader(source, text)
    folder = Path(source).parent if source != "<spec>" else Path.cwd()
    extra = sorted(set(data) - set(TOP_KEYS))
    if extra:
        raise reader.fail(extra[0], f"unknown key (a spec has: {', '.join(TOP_KEYS)})")
    name = data.get("experiment")
    if name is None:
        raise reader.fail("experiment", f"missing (one of: {', '.join(EXPERIMENTS)})")
    if name in NOT_YET_AVAILABLE:
        raise reader.fail(
            "experiment",
            f"{name!r} is not yet available in predinav (available: {', '.join(EXPERIMENTS)})",
        )
    if name not in EXPERIMENTS:
        raise reader.fail(
            "experiment", f"unknown experiment {name!r} (one of: {', '.join(EXPERIMENTS)})"
        )
    exp = EXPERIMENTS[name]
    description = data.get("description", "")
    if not isinstance(description, str):
        raise reader.fail("description", "must be a string")
    if exp.uses_scenarios:
        for key in ("scenarios", "seeds"):
            if key not in data:
                raise reader.fail(key, f"missing ({TOP_KEYS[key]})")
        scenarios = _scenarios(reader, data["scenarios"], folder)
        seeds: tuple[int | None, ...] = _seeds(reader, data["seeds"])
        if "scans" in data:
            raise reader.fail("scans", f"applies to killian only, not {name}")
    else:
        for key in ("scenarios", "seeds"):
            if key in data:
                raise reader.fail(key, f"{name} runs on its log alone: no {key}")
        scenarios, seeds = (name,), (None,)
    max_steps = _int(reader, data, "max_steps", 1)
    if max_steps is not None and name not in ("drift", "track"):
        hint = "; set task.max_steps in [params]" if "task" in exp.roots else ""
        raise reader.fail("max_steps", f"applies to drift and track only, not {name}{hint}")
    motions = _motions(reader, data, name)
    scans = _int(reader, data, "scans", 2)
    retries = _int(reader, data, "retries", 0)
    retries = 2 if retries is None else retries

    tables = {}
    for key in ("params", "grid"):
        table = data.get(key, {})
        if not isinstance(table, dict):
            raise reader.fail(key, f"must be a table ([{key}])")
        tables[key] = _flatten(table)
    fixed = []
    for path, value in tables["params"]:
        hint = _hint(reader, name, "params", path)
        try:
            fixed.append((path, coerce(value, hint)))
        except PathError as exc:
            raise reader.fail(f"params.{path}", str(exc)) from None
    grid = []
    for path, values in tables["grid"]:
        key = f"grid.{path}"
        if path in dict(fixed):
            raise reader.fail(key, "is also set in [params]")
        hint = _hint(reader, name, "grid", path)
        if not isinstance(values, list) or not values:
            raise reader.fail(key, f"must be a non-empty list of values, got {values!r}")
        try:
            axis = tuple(coerce(v, hint) for v in values)
        except PathError as exc:
            raise reader.fail(key, str(exc)) from None
        if len(set(map(repr, axis))) != len(axis):
            raise reader.fail(key, f"holds a value twice: {values!r}")
        grid.append((path, axis))
    spec = SweepSpec(
        source, name, description, scenarios, seeds, tuple(fixed), tuple(grid), max_steps,
        scans, retries, motions,
    )  # fmt: skip
    _check_points(reader, spec)
    return spec


def _check_points(reader: _Reader, spec: SweepSpec) -> None:
    """Build each value's, then each point's configuration: the dataclasses' own checks, before
    any run. A value alone names its key; a combination that fails names the point's values."""
    exp = EXPERIMENTS[spec.experiment]
    base = Point(spec.experiment, spec.scenarios[0], spec.seeds[0], (), spec.max_steps, spec.scans,
                 spec.motions[0] if spec.motions else None)  # fmt: skip
    for where, items in (("params", [(p, (v,)) for p, v in spec.fixed]), ("grid", spec.grid)):
        for path, values in items:
            for value in values:
                try:
                    exp.build(_with(base, ((path, value),)))
                except PredinavError as exc:
                    raise reader.fail(f"{where}.{path}", f"{value!r}: {exc}") from None
    seen: set[tuple] = set()
    for point in spec.points():
        if point.values in seen:
            continue
        seen.add(point.values)
        try:
            exp.build(point)
        except PredinavError as exc:
            values = ", ".join(f"{p} = {v!r}" for p, v in point.values)
            raise reader.fail("", f"the point {values}: {exc}") from None


def _with(point: Point, values: tuple[tuple[str, Any], ...]) -> Point:
    return replace(point, values=values)


def load_spec(path: str | Path) -> SweepSpec:
    """Read and check a spec file; every problem is a SweepError naming the file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise SweepError(f"{path}: cannot read the sweep spec: {exc.strerror}") from None
    except UnicodeDecodeError:
        raise SweepError(f"{path}: the sweep spec is not UTF-8 text") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path}: invalid TOML: {exc}") from None
    return parse_spec(data, str(path), text)
