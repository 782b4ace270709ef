"""Arguments that several commands share, and the value checks of every flag, defined once.

Each checker is an argparse ``type=``: it turns the text into a value or raises
``argparse.ArgumentTypeError`` with the allowed range, so that a bad value is refused, naming
its flag, before any work starts.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

# The simulator's perception-noise defaults (VisionParams; docs/interpretation.md, "The visual
# system"),
# repeated here so that ``--help`` need not import the simulator; a test holds them equal.
ANGLE_NOISE_DEG = 0.5
DEPTH_NOISE = 0.01

MAX_ANGLE_NOISE_DEG = 45.0
"""Bearing noise beyond this (degrees, one standard deviation) leaves no usable view."""

MAX_DEPTH_NOISE = 0.5
"""Depth noise beyond this fraction (one standard deviation) leaves no usable depth."""

JOBS_PER_CPU = 4
"""``--jobs`` may be at most this many processes per CPU (``os.cpu_count()``)."""

MAX_STEPS = 10**9
"""The largest step count a flag takes (a day at 10,000 steps per second)."""

MAX_FPS = 240.0
"""The highest frame rate of the viewer."""


def _fail(message: str) -> argparse.ArgumentTypeError:
    return argparse.ArgumentTypeError(message)


def _short(text: str) -> str:
    """The text as given, cut and quoted for a one-line message."""
    return repr(text if len(text) <= 40 else text[:37] + "...")


def int_range(low: int, high: int | None = None, what: str = "an integer") -> Callable[[str], int]:
    """A ``type=`` for integers in [low, high] (no upper bound when ``high`` is None)."""

    def parse(text: str) -> int:
        try:
            value = int(text.strip(), 10)
        except ValueError:
            raise _fail(f"must be {what}, got {_short(text)}") from None
        if value < low or (high is not None and value > high):
            bound = f">= {low}" if high is None else f"in {low}..{high}"
            raise _fail(f"must be {what} {bound}, got {value}")
        return value

    parse.__name__ = "integer"  # argparse names the type in its messages
    return parse


def float_range(
    low: float,
    high: float,
    low_open: bool = False,
    what: str = "a number",
    high_open: bool = False,
) -> Callable[[str], float]:
    """A ``type=`` for finite numbers in [low, high] (an end left out with ``low_open`` or
    ``high_open``)."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise _fail(f"must be {what}, got {_short(text)}") from None
        too_low = value <= low if low_open else value < low
        too_high = value >= high if high_open else value > high
        if not math.isfinite(value) or too_low or too_high:
            bound = f"{'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"
            raise _fail(f"must be {what} in {bound}, got {_short(text)}")
        return value

    parse.__name__ = "number"
    return parse


seed = int_range(0, None, "an integer")
"""``--seed``: a NumPy seed, a non-negative integer."""

count = int_range(1, MAX_STEPS, "a positive integer")
"""``--runs``, ``--steps``, ``--max-steps``, ``--scans``: at least 1."""

index = int_range(0, MAX_STEPS, "a non-negative integer")
"""``--start-cell``, ``--goal-cell``: an index into the route's sequence of place cells."""

angle_noise = float_range(0.0, MAX_ANGLE_NOISE_DEG, what="a bearing noise in degrees")
depth_noise = float_range(0.0, MAX_DEPTH_NOISE, what="a depth noise fraction")
fps = float_range(0.0, MAX_FPS, low_open=True, what="a frame rate")
positive = float_range(0.0, 1e6, low_open=True, what="a positive number")
non_negative = float_range(0.0, 1e6, what="a non-negative number")
coordinate = float_range(-1e6, 1e6, what="a finite number")


renew_turn = float_range(0.0, 180.0, what="a turn in degrees", high_open=True)
"""``--renew-turn``: degrees in [0, 180) (0: off)."""
refine_steps = int_range(0, 1000, what="a number of steps")
"""``--refine-steps``: views of a new place cell and its parent, 0..1000 (0: off)."""


def spacing_list(text: str) -> tuple[float, ...]:
    """``--spacings``: comma-separated grid spacings in BU, each in (0, 10]."""
    one = float_range(0.0, 10.0, low_open=True, what="a spacing in BU")
    items = [v for v in text.split(",") if v.strip()]
    if not items:
        raise _fail(f"must be comma-separated spacings in BU, got {_short(text)}")
    return tuple(one(v) for v in items)


def max_jobs() -> int:
    """The most parallel processes ``--jobs`` takes: ``JOBS_PER_CPU`` per CPU."""
    return JOBS_PER_CPU * (os.cpu_count() or 1)


def jobs(text: str) -> int:
    """``--jobs``: 1 .. ``max_jobs()`` processes."""
    return int_range(
        1, max_jobs(), f"a number of processes (this machine has {os.cpu_count()} CPUs)"
    )(text)


def out_file(suffixes: tuple[str, ...] = (), what: str = "file") -> Callable[[str], str]:
    """A ``type=`` for an output file: not a folder, its folder existing, the right suffix
    (``what`` names the kind of file in the message, e.g. "PNG picture")."""

    def parse(text: str) -> str:
        path = Path(text)
        try:
            if not text or path.is_dir():
                raise _fail(f"{_short(text)} is a folder; give a file name")
            if suffixes and path.suffix.lower() not in suffixes:
                names = " or ".join(f"FILE{s}" for s in suffixes)
                raise _fail(f"{_short(text)}: the {what} needs a name {names}")
            parent = path.parent
            if not parent.is_dir():
                raise _fail(f"{_short(text)}: folder {_short(str(parent))} does not exist")
        except OSError as exc:  # e.g. a name too long for the file system
            raise _fail(f"{_short(text)}: {exc.strerror or exc}") from None
        return text

    parse.__name__ = "file"
    return parse


def add_noise_args(p: argparse.ArgumentParser, defaults: bool = True) -> None:
    """``--angle-noise DEG`` and ``--depth-noise FRACTION``: the seeded perception noise.

    With ``defaults=False`` both default to None (the command's own defaults apply)."""
    p.add_argument(
        "--angle-noise",
        type=angle_noise,
        default=ANGLE_NOISE_DEG if defaults else None,
        metavar="DEG",
        help=f"bearing noise standard deviation in degrees, 0..{MAX_ANGLE_NOISE_DEG:g} "
        f"(default {ANGLE_NOISE_DEG})",
    )
    p.add_argument(
        "--depth-noise",
        type=depth_noise,
        default=DEPTH_NOISE if defaults else None,
        metavar="FRACTION",
        help=f"multiplicative depth noise standard deviation, 0..{MAX_DEPTH_NOISE:g} "
        f"(default {DEPTH_NOISE})",
    )


def add_seed_arg(p: argparse.ArgumentParser, help: str = "seed of the perception noise") -> None:
    """``--seed N``: a non-negative integer (default 0)."""
    p.add_argument("--seed", type=seed, default=0, metavar="N", help=f"{help} (default 0)")


MODEL_FEATURES: dict[str, str] = {
    "relaxation": "pose-graph relaxation of the map at each loop closure, with the chi-square "
    "gate (MapRelaxationParams)",
    "relocalisation": "deciding when lost and searching the map to relock (RelocalisationParams)",
    "all_round": "the context update teaching the place cells around the agent the sides they "
    "never saw (PlaceCellParams.all_round)",
}
"""The model's capabilities beyond the paper, each with a ``--NAME on|off`` flag."""


def add_model_args(p: argparse.ArgumentParser) -> None:
    """``--model default|paper`` and ``--relaxation/--relocalisation/--all-round on|off``."""
    g = p.add_argument_group(
        "model", "which model runs: this release's defaults or the paper's, and each capability"
    )
    g.add_argument(
        "--model",
        choices=("default", "paper"),
        default="default",
        help="default: one set of defaults for every world (NavigatorParams()); paper: the model "
        "as published, Gay et al. 2021 (NavigatorParams.paper(): place cells at border cells "
        "only, no relaxation, no relocalisation, one-sided contexts, recognition at the border "
        "event; in this release the two differ in the place cell made after a turn, "
        "--renew-turn, in refined frames, --refine-steps, in the steady tracking window, "
        "--set grid_modules.0.steady_radius=none, and in the heading prior, --set "
        "grid_modules.0.heading_weight=0); the flags below then switch "
        "single capabilities; on a map loaded with --map, paper switches its three "
        "capabilities off (default: default)",
    )
    for name, text in MODEL_FEATURES.items():
        g.add_argument(
            "--" + name.replace("_", "-"),
            choices=("on", "off"),
            default=None,
            help=f"{text} (default: as --model says)",
        )
    g.add_argument(
        "--renew-turn",
        type=renew_turn,
        default=None,
        metavar="DEG",
        help="also make a new place cell once the agent has turned more than DEG degrees from "
        "the heading the active one was recorded at (NavigatorParams.renew_turn_deg; 0: never, "
        "the paper's model; default: as --model says, 60 or 0). A new map only: a map keeps "
        "the parameters it was made with",
    )
    g.add_argument(
        "--refine-steps",
        type=refine_steps,
        default=None,
        metavar="N",
        help="match the view in a new place cell's parent as well for N steps and re-anchor the "
        "new frame by the median disagreement (GraphParams.refine_steps; default: as --model "
        "says, 8 or 0, the paper's model). A new map only: a map keeps the parameters it was "
        "made with",
    )
    g.add_argument(
        "--set",
        type=param_setting,
        action="append",
        default=None,
        metavar="PATH=VALUE",
        dest="settings",
        help="set any model parameter by its dotted path in the parameter dataclasses "
        "(model/params.py), as sweep specs name them, the value in TOML: --set "
        "graph.distinct_shifts=[1.0] --set grid_modules.0.prediction_weight=0.01 (strings "
        "may go unquoted; none for None); repeatable, applied after the flags above. A new "
        "map only: a map keeps the parameters it was made with",
    )


def param_setting(text: str) -> tuple[str, Any]:
    """``PATH=VALUE`` of ``--set``: the dotted path and the value read as TOML (a bare word that
    is not TOML is taken as a string). The path is checked against the parameters later, when
    the command's parameters are known."""
    import tomllib

    path, eq, value = text.partition("=")
    path, value = path.strip(), value.strip()
    if not eq or not path or not value:
        raise _fail(f"expected PATH=VALUE (e.g. graph.drift_bound=0.6), got {text!r}")
    if not all(part.isidentifier() or part.isdigit() for part in path.split(".")):
        raise _fail(f"{path!r} is not a dotted parameter path (e.g. grid_modules.0.spacing)")
    try:
        return path, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        if value.replace("_", "").replace("-", "").isalnum():
            return path, value
        raise _fail(f"{path}: {value!r} is not a TOML value (a number, true/false, a "
                    "[list], a \"string\")") from None


def _settings(args: argparse.Namespace, params: Any) -> Any:
    """``params`` with every ``--set`` applied; a PredinavError naming the flag when a path or
    a value does not fit."""
    settings = getattr(args, "settings", None)
    if not settings:
        return params
    from predinav.errors import PredinavError
    from predinav.sweep.paths import PathError, coerce, leaf_hint, with_value

    for path, value in settings:
        try:
            params = with_value(params, path, coerce(value, leaf_hint(params, path)))
        except (PathError, PredinavError) as exc:  # the path, or the dataclass's own check
            raise PredinavError(f"--set {path}: {exc}") from None
    return params


def model_params(args: argparse.Namespace, base: Any = None) -> Any:
    """The NavigatorParams the flags of :func:`add_model_args` ask for. ``base``: the defaults of
    a command with its own (a laser's), for which ``--model paper`` switches the capabilities
    and refined frames off and keeps the rest."""
    from dataclasses import replace

    from predinav.model.params import NavigatorParams

    paper = getattr(args, "model", "default") == "paper"
    if base is None:
        params = NavigatorParams.paper() if paper else NavigatorParams()
    else:
        params = base
        if paper:  # the capabilities, and the refined frames a laser's defaults inherit
            for name in MODEL_FEATURES:
                params = _with_feature(params, name, False)
            steps = NavigatorParams.paper().graph.refine_steps
            params = replace(params, graph=replace(params.graph, refine_steps=steps))
    for name in MODEL_FEATURES:
        choice = getattr(args, name, None)
        if choice is not None:
            params = _with_feature(params, name, choice == "on")
    turn = getattr(args, "renew_turn", None)
    if turn is not None:
        params = replace(params, renew_turn_deg=turn or None)
    steps = getattr(args, "refine_steps", None)
    if steps is not None:
        params = replace(params, graph=replace(params.graph, refine_steps=steps))
    return _settings(args, params)


def _map_keeps(flag: str, name: str, value: object) -> None:
    """Refuse ``flag`` (as given) on a loaded map, whose parameter ``name`` is ``value``."""
    from predinav.errors import PredinavError

    raise PredinavError(
        f"{flag}: a map keeps the parameters it was made with ({name} {value}); give it when "
        "the map is created"
    )


def switch_model(navigator: Any, args: argparse.Namespace) -> None:
    """The flags of :func:`add_model_args` applied to a navigator made elsewhere (a saved map
    keeps its parameters): ``--model paper`` switches its capabilities off, each flag sets one."""
    paper = getattr(args, "model", "default") == "paper"
    turn = getattr(args, "renew_turn", None)
    if turn is not None and (turn or None) != navigator.params.renew_turn_deg:
        _map_keeps(f"--renew-turn {turn:g}", "renew_turn_deg", navigator.params.renew_turn_deg)
    steps = getattr(args, "refine_steps", None)
    if steps is not None and steps != navigator.params.graph.refine_steps:
        _map_keeps(f"--refine-steps {steps}", "refine_steps", navigator.params.graph.refine_steps)
    if getattr(args, "settings", None):
        from predinav.sweep.paths import value_at

        wanted = _settings(args, navigator.params)
        for path, _ in args.settings:
            have = value_at(navigator.params, path)
            if value_at(wanted, path) != have:
                _map_keeps(f"--set {path}", path, have)
    for name in MODEL_FEATURES:
        choice = getattr(args, name, None)
        if choice is not None:
            setattr(navigator, name, choice == "on")
        elif paper:
            setattr(navigator, name, False)


def _with_feature(params: Any, name: str, on: bool) -> Any:
    """``params`` with one capability of :data:`MODEL_FEATURES` switched."""
    from dataclasses import replace

    if name == "all_round":
        return replace(params, place_cell=replace(params.place_cell, all_round=on))
    return replace(params, **{name: replace(getattr(params, name), enabled=on)})


ODOMETRY_NOISE_KEYS: dict[str, str] = {
    "scale": "scale_error",
    "forward": "forward_noise",
    "forward-floor": "forward_floor",
    "turn": "turn_noise",
    "turn-floor": "turn_floor_deg",
    "bias": "bias_initial_deg",
    "bias-walk": "bias_walk_deg",
}
"""``--odometry-noise`` keys and the ``OdometryParams`` field each sets."""

TRANSLATION_KEYS = ("scale", "forward", "forward-floor")
"""The keys a gyro alone (``--odometry imu``) has no use for."""


def odometry_noise(text: str) -> dict[str, float]:
    """``--odometry-noise``: comma-separated KEY=VALUE pairs (keys of ``ODOMETRY_NOISE_KEYS``),
    each value checked by ``OdometryParams``; returns {field: value}."""
    from predinav.errors import PredinavError
    from predinav.sim.odometry import OdometryParams

    values: dict[str, float] = {}
    known = ", ".join(ODOMETRY_NOISE_KEYS)
    for item in (v.strip() for v in text.split(",")):
        key, eq, raw = item.partition("=")
        key = key.strip().replace("_", "-")
        if not eq or key not in ODOMETRY_NOISE_KEYS:
            raise _fail(f"must be KEY=VALUE pairs with keys {known}, got {_short(item or text)}")
        if ODOMETRY_NOISE_KEYS[key] in values:
            raise _fail(f"gives {key} twice")
        try:
            value = float(raw)
        except ValueError:
            raise _fail(f"{key} must be a number, got {_short(raw)}") from None
        values[ODOMETRY_NOISE_KEYS[key]] = value
    try:
        OdometryParams(**values)
    except PredinavError as exc:
        raise _fail(str(exc)) from None
    return values


odometry_noise.__name__ = "noise"


def add_run_args(
    p: argparse.ArgumentParser,
    out_help: str,
    max_steps_help: str = "stop each run after N steps (default: the whole route)",
) -> None:
    """``--out DIR`` (default predinav-out), ``--jobs N`` and ``--max-steps N``: where an
    experiment writes, how many processes run its seeds, and each run's step budget."""
    p.add_argument("--out", default="predinav-out", metavar="DIR", help=out_help)
    p.add_argument(
        "--jobs",
        type=jobs,
        default=1,
        metavar="N",
        help=f"parallel processes, at most {JOBS_PER_CPU} per CPU (default 1)",
    )
    p.add_argument("--max-steps", type=count, default=None, metavar="N", help=max_steps_help)


GENERATED_KINDS = ("rooms", "maze", "arena", "campus", "all")
"""What ``--kind`` takes: a generator's kind, or all (rooms, maze and arena)."""


def add_world_args(p: argparse.ArgumentParser, condition: str = "") -> None:
    """``--worlds N`` (default 20) and ``--size W H``: how many generated worlds of each kind,
    and their size; ``condition`` prefixes the help (e.g. "with --kind: ")."""
    p.add_argument(
        "--worlds", type=count, default=20, help=f"{condition}worlds of each kind (default 20)"
    )
    p.add_argument(
        "--size",
        nargs=2,
        type=int_range(1, 100_000, "a size in BU"),
        default=None,
        metavar=("W", "H"),
        help=f"{condition}world size in BU (default: each kind's default)",
    )


def generated_kinds(kind: str) -> tuple[str, ...]:
    """The kinds ``--kind`` asks for (all: rooms, maze and arena), refused in one line."""
    from predinav.errors import PredinavError
    from predinav.experiments.generalise import ALL_KINDS

    if kind not in GENERATED_KINDS:
        raise PredinavError(
            f"--kind must be one of {', '.join(GENERATED_KINDS)}, got {kind!r}"
        )
    return ALL_KINDS if kind == "all" else (kind,)


def add_odometry_args(
    p: argparse.ArgumentParser, default: str = "none", blind: bool = True
) -> None:
    """``--odometry none|wheel|imu``, ``--odometry-noise KEY=VALUE,...`` and (with ``blind``)
    ``--blind-from STEP --blind-steps N``: self-motion fused with vision, and a stretch without
    sight."""
    g = p.add_argument_group(
        "self-motion",
        "simulated odometry given to the model with each view"
        + (", and a dark stretch" if blind else ""),
    )
    g.add_argument(
        "--odometry",
        choices=("none", "wheel", "imu") if default == "none" else ("wheel", "imu"),
        default=default,
        help=("none: vision alone (the paper's model); " if default == "none" else "")
        + "wheel: wheel encoders and the robot's gyro (distance and turn); imu: a phone's gyro "
        "(the turn only) (default: " + default + ")",
    )
    g.add_argument(
        "--odometry-noise",
        type=odometry_noise,
        default=None,
        metavar="KEY=VALUE,...",
        help="override the odometry's defaults: scale (the translation's scale error, 0.02 for "
        "wheels), forward and forward-floor (per-step deviation of the translation: a fraction "
        "of the step plus BU), turn and turn-floor (the same for the turn: a fraction plus "
        "degrees), bias (the gyro's bias at the start, deg per step) and bias-walk (its random "
        "walk, deg per step per sqrt(step)); e.g. scale=0.05,bias-walk=1e-4",
    )
    if not blind:
        return
    g.add_argument(
        "--blind-from",
        type=int_range(1, MAX_STEPS, "a step index"),
        default=None,
        metavar="STEP",
        help="the first view (0 is the start) that reaches the model empty (with --blind-steps)",
    )
    g.add_argument(
        "--blind-steps",
        type=count,
        default=None,
        metavar="N",
        help="how many views from --blind-from reach the model empty",
    )


def odometry_config(args: argparse.Namespace) -> tuple[Any, Any]:
    """The ``OdometryParams`` (or None) and ``BlindSpan`` (or None) that the flags of
    :func:`add_odometry_args` ask for; a flag that makes no sense with another is refused."""
    from predinav.errors import PredinavError
    from predinav.sim.odometry import OdometryParams
    from predinav.sim.simulation import BlindSpan

    kind = getattr(args, "odometry", "none")
    noise = getattr(args, "odometry_noise", None)
    odometry = None
    if kind == "none":
        if noise is not None:
            raise PredinavError("--odometry-noise needs --odometry wheel or imu")
    else:
        noise = noise or {}
        if kind == "imu":
            unused = [k for k in TRANSLATION_KEYS if ODOMETRY_NOISE_KEYS[k] in noise]
            if unused:
                raise PredinavError(
                    f"--odometry-noise {', '.join(unused)}: --odometry imu measures no translation"
                )
        odometry = OdometryParams(kind=kind, **noise)
    start, steps = getattr(args, "blind_from", None), getattr(args, "blind_steps", None)
    if (start is None) != (steps is None):
        given, missing = ("--blind-from", "--blind-steps")[:: 1 if steps is None else -1]
        raise PredinavError(f"{given} needs {missing}")
    blind = None if start is None else BlindSpan(start, steps)
    return odometry, blind


def check_blind_within_worlds(
    blind: Any, names: list[str], max_steps: int | None = None
) -> None:
    """:func:`check_blind_within_route` for each scenario of ``names`` (generated worlds: each is
    built, a fraction of a second each), before any run."""
    if blind is None:
        return
    import sys

    from predinav.experiments.common import resolve_scenario

    if len(names) > 1:
        print(f"checking --blind-from against the routes of {len(names)} worlds", file=sys.stderr,
              flush=True)  # fmt: skip
    for name in names:
        check_blind_within_route(blind, resolve_scenario(name), max_steps)


def check_blind_within_route(blind: Any, scenario: Any, max_steps: int | None = None) -> None:
    """Refuse a ``--blind-from`` at or beyond the last view of a run along the scenario's route
    (or of ``max_steps`` views), before any work."""
    from predinav.errors import PredinavError
    from predinav.sim import route_steps

    if blind is None:
        return
    views = int(route_steps(scenario.start, scenario.waypoints, scenario.speed,
                            scenario.turn_rate)) + 1  # fmt: skip
    if max_steps is not None:
        views = min(views, max_steps)
    if blind.start >= views:
        raise PredinavError(
            f"--blind-from {blind.start}: a run on {scenario.label} has about {views} views "
            f"(0 .. {views - 1})"
        )
