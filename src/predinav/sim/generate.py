"""Scenario generator: block worlds of several kinds, made from a seed, with a planned route.

Worlds nobody tuned the model for. Each kind draws a layout from a seeded generator, colours a
few exposed wall faces as markers (walls are mostly green, like ``loop``), and plans the route
that stands for the paper's "manual control":

- ``rooms``: an office floor: a grid of corridors (2-3 BU wide; the grid makes loops), the
  blocks between them split into rooms of several sizes with 2 BU doors onto the corridors,
  some rooms with a second door (through-rooms) and some open halls;
- ``maze``: corridors 2-4 BU wide on a lattice, a random spanning tree of the lattice cells
  plus a few extra openings (at least one loop);
- ``arena``: an open square with scattered pillars, a few of them coloured;
- ``campus``: large: several ``rooms`` buildings with entrances, on open ground with scattered
  trees and tree-free paths between the entrances.

The route is planned on the occupancy grid of 1 BU cells: shortest paths (Dijkstra, slightly
dearer near walls) through cell centres, which keep 0.5 BU from every block, ordered as a tour
(nearest neighbour, then 2-opt) of targets that cover the free space (for ``campus``: every
room of every building), back to the start; then pulled into straight legs that keep
``clearance`` BU from every block (checked exactly, segment against square). ``route="forage"``
follows RatInABox's random foraging instead (open kinds only), then the shortest way back.

``generate(kind, seed, size)`` returns a ``GeneratedWorld``; its ``to_toml()`` is a scenario
file (docs/scenarios.md) that is the same, byte for byte, for the same arguments. A generated
world is also named without a file as ``generate:KIND:SEED`` or ``generate:KIND:SEED:WxH``
(``load_scenario``).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy import ndimage
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import dijkstra

from predinav.errors import ScenarioError
from predinav.sim.world import World

KINDS: tuple[str, ...] = ("rooms", "maze", "arena", "campus")
"""The kinds of world the generator makes."""

ROUTES: tuple[str, ...] = ("plan", "forage")
"""How the route is made: a planned tour, or RatInABox's random foraging (open kinds)."""

FORAGE_KINDS: tuple[str, ...] = ("arena", "campus")
"""The open kinds, where random foraging makes sense."""

DEFAULT_SIZES: dict[str, tuple[int, int]] = {
    "rooms": (40, 30),
    "maze": (31, 31),
    "arena": (24, 24),
    "campus": (300, 300),
}
"""World size (W, H) in BU when none is given."""

MIN_SIZES: dict[str, tuple[int, int]] = {
    "rooms": (14, 14),
    "maze": (11, 11),
    "arena": (10, 10),
    "campus": (90, 90),
}
"""The smallest size (W, H) each kind can be laid out in."""

MAX_SIDE = 1000
"""The largest side (BU) accepted: a 1000 x 1000 world is already a million cells."""

GENERATOR_VERSION = 1
"""Written into every description: the same seed gives the same file within one version."""

PREFIX = "generate:"
"""Scenario names starting with this are generated worlds, ``generate:KIND:SEED[:WxH]``."""

_GREEN, _RED, _BLUE, _YELLOW = 1, 2, 3, 4
_MARKER_CODES = (_RED, _BLUE, _YELLOW)
_CHARS = {0: ".", _GREEN: "#", _RED: "R", _BLUE: "B", _YELLOW: "Y"}
_KIND_STREAM = {k: i + 1 for i, k in enumerate(KINDS)}


@dataclass(frozen=True)
class GeneratorParams:
    """The generator's knobs (shared by every kind); the defaults make the worlds of the docs."""

    radius: float = 0.2
    """The agent's radius (BU), written to the scenario (the simulator's default)."""
    speed: float = 0.05
    """BU per forward step, written to the scenario (the simulator's default)."""
    turn_rate_deg: float = 5.0
    """Degrees per turning step, written to the scenario (the simulator's default)."""
    clearance: float = 0.5
    """Every leg keeps at least this distance (BU) from every block: more than the radius so
    the agent's disc never grazes a corner, at most 0.5 so that a path through cell centres
    (0.5 BU from any block) can always be pulled into legs."""
    target_spacing: float = 4.0
    """Side (BU) of the squares of which the tour visits one free cell each (the one furthest
    from the walls): every free cell lies within a few BU of the route."""
    wall_cost: float = 0.3
    """Extra cost per BU of a path step for each BU its cells lie within 1.5 BU of a block:
    paths keep to the middle of wide corridors and away from pillars."""
    marker_faces: int = 40
    """One coloured marker per this many exposed green wall cells (at least two per world)."""
    max_leg: float = 40.0
    """Legs are at most this long (BU): long straight legs are split, as a person would pause."""
    forage_length: float = 6.0
    """A foraging route is this many times the square root of the free area long (BU)."""
    forage_dt: float = 0.1
    """RatInABox's time step (s) for foraging routes: coarser than its 50 Hz default, since
    the path is kept only every ``forage_spacing`` BU and each of its steps costs milliseconds."""
    forage_spacing: float = 2.0
    """The rat's path is kept as a waypoint every this many BU of its length."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.radius < 0.5:
            raise ScenarioError(f"GeneratorParams.radius must be in [0, 0.5), got {self.radius}")
        if not self.radius <= self.clearance <= 0.5:
            raise ScenarioError(
                f"GeneratorParams.clearance must be in [radius, 0.5], got {self.clearance}"
            )
        for name in (
            "speed",
            "turn_rate_deg",
            "target_spacing",
            "max_leg",
            "forage_length",
            "forage_dt",
            "forage_spacing",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ScenarioError(f"GeneratorParams.{name} must be > 0, got {v!r}")
        if not (math.isfinite(self.wall_cost) and self.wall_cost >= 0):
            raise ScenarioError(f"GeneratorParams.wall_cost must be >= 0, got {self.wall_cost}")
        if self.marker_faces < 1:
            raise ScenarioError(
                f"GeneratorParams.marker_faces must be >= 1, got {self.marker_faces}"
            )


@dataclass(frozen=True, eq=False)
class GeneratedWorld:
    """A generated world: the grid (H, W) of cell codes, row 0 south; the start (x, y, heading
    in degrees); the waypoints (N, 2), the last one the start; and how it was made."""

    kind: str
    seed: int
    size: tuple[int, int]
    route: str
    grid: np.ndarray
    start: tuple[float, float, float]
    waypoints: np.ndarray
    summary: str
    """What the layout holds, in words, for the description."""
    params: GeneratorParams = field(default_factory=GeneratorParams)
    buildings: tuple[tuple[int, int, int, int], ...] = ()
    """Campus: each building's cells (col0, row0, width, height), all of which the route
    tours; empty for the other kinds, whose route tours the whole free space."""

    @property
    def name(self) -> str:
        """The scenario's name (no ':'): ``KIND-SEED-WxH``, with ``-forage`` for foraging."""
        tail = "-forage" if self.route == "forage" else ""
        return f"{self.kind}-{self.seed}-{self.size[0]}x{self.size[1]}{tail}"

    @property
    def command(self) -> str:
        """The command that makes this world again."""
        cmd = f"predinav scenarios generate {self.kind} --seed {self.seed}"
        cmd += f" --size {self.size[0]} {self.size[1]}"
        return cmd + (" --route forage" if self.route == "forage" else "")

    @property
    def route_length(self) -> float:
        """Length of the route from the start through every waypoint (BU)."""
        pts = np.vstack([[self.start[:2]], self.waypoints])
        return float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))

    @property
    def description(self) -> str:
        return (
            f"Generated by `{self.command}` (generator {GENERATOR_VERSION}): {self.summary}; "
            f"route: {_ROUTE_WORDS[self.route]}, {len(self.waypoints)} legs, "
            f"{self.route_length:.1f} BU"
        )

    def layout_rows(self) -> list[str]:
        """The layout as scenario-file rows, north first."""
        return ["".join(_CHARS[int(c)] for c in row) for row in self.grid[::-1]]

    def to_toml(self) -> str:
        """The scenario file (docs/scenarios.md); the same world gives the same text."""
        p = self.params
        x, y, h = self.start
        lines = [
            f"# {self.command}",
            f'name = "{self.name}"',
            f'description = "{self.description}"',
            "",
            "[world]",
            'layout = """',
            *self.layout_rows(),
            '"""',
            "",
            "[agent]",
            f"start = [{x:.1f}, {y:.1f}, {h:.1f}]",
            f"speed = {p.speed!r}",
            f"turn_rate = {p.turn_rate_deg!r}",
            f"radius = {p.radius!r}",
            "",
            "[route]",
            "waypoints = [",
        ]
        pts = [f"[{wx:.1f}, {wy:.1f}]" for wx, wy in self.waypoints]
        for k in range(0, len(pts), 8):
            lines.append("    " + ", ".join(pts[k : k + 8]) + ",")
        lines.append("]")
        return "\n".join(lines) + "\n"


_ROUTE_WORDS = {
    "plan": "a planned tour of the free space and back to the start",
    "forage": "RatInABox random foraging, then the shortest way back to the start",
}


def check_request(
    kind: str, seed: int, size: tuple[int, int] | None, route: str
) -> tuple[int, int]:
    """Validate a request before any work; returns the size to use. Errors name the argument."""
    if kind not in KINDS:
        raise ScenarioError(f"unknown world kind {kind!r} (kinds: {', '.join(KINDS)})")
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise ScenarioError(f"the seed must be an integer >= 0, got {seed!r}")
    if route not in ROUTES:
        raise ScenarioError(f"unknown route {route!r} (routes: {', '.join(ROUTES)})")
    if route == "forage" and kind not in FORAGE_KINDS:
        raise ScenarioError(
            f"route 'forage' is for the open kinds ({', '.join(FORAGE_KINDS)}), not {kind!r}"
        )
    w, h = DEFAULT_SIZES[kind] if size is None else (int(size[0]), int(size[1]))
    mw, mh = MIN_SIZES[kind]
    if w < mw or h < mh:
        raise ScenarioError(
            f"size {w} x {h} is too small for kind {kind!r} (at least {mw} x {mh} BU)"
        )
    if w > MAX_SIDE or h > MAX_SIDE:
        raise ScenarioError(f"size {w} x {h} is too large (at most {MAX_SIDE} BU a side)")
    return w, h


Forager = Callable[[World, float, float, float, int, float], np.ndarray]
"""``forager(world, clearance, length_bu, bu_per_m, seed, dt) -> xy (T, 2)``: an animal's random
foraging path of about ``length_bu`` in the world (whose free space is ``bu_per_m`` BU per metre
of the animal's box), seeded; ``predinav.motion.sources.forager`` gives RatInABox's. The
simulator does not import the motion sources itself: they sit above it."""


def generate(
    kind: str,
    seed: int,
    size: tuple[int, int] | None = None,
    route: Literal["plan", "forage"] = "plan",
    params: GeneratorParams | None = None,
    forager: Forager | None = None,
) -> GeneratedWorld:
    """One world of ``kind`` from ``seed`` (an int >= 0), ``size`` (W, H) BU or the kind's
    default; the same arguments give the same world. ``route="forage"`` needs ``forager``."""
    w, h = check_request(kind, seed, size, route)
    if route == "forage" and forager is None:
        raise ScenarioError(
            "route 'forage' needs a forager (predinav.motion.sources.forager: RatInABox)"
        )
    params = params or GeneratorParams()
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), _KIND_STREAM[kind]]))
    maker = {"rooms": _make_rooms, "maze": _make_maze, "arena": _make_arena, "campus": _make_campus}
    layout = maker[kind](w, h, rng)
    n_markers = _add_markers(layout.grid, rng, params.marker_faces)
    planner = _Planner(layout.grid, params)
    if route == "forage":
        cells, anchors = _forage_cells(planner, layout, int(seed), params, forager)
    else:
        cells, anchors = planner.tour(layout.start, layout.targets, layout.groups)
    pts = planner.pull(cells, anchors)
    start = pts[0]
    heading = math.degrees(math.atan2(pts[1][1] - start[1], pts[1][0] - start[0]))
    summary = f"{layout.summary}, {n_markers} coloured markers"
    return GeneratedWorld(
        kind=kind,
        seed=int(seed),
        size=(w, h),
        route=route,
        grid=layout.grid,
        start=(float(start[0]), float(start[1]), float(round(heading))),
        waypoints=np.array(pts[1:], dtype=np.float64),
        summary=summary,
        params=params,
        buildings=layout.buildings,
    )


def parse_generated_name(spec: str) -> tuple[str, int, tuple[int, int] | None]:
    """``generate:KIND:SEED`` or ``generate:KIND:SEED:WxH`` into (kind, seed, size)."""
    parts = spec.split(":")
    usage = "a generated world is named generate:KIND:SEED or generate:KIND:SEED:WxH"
    if parts[0] + ":" != PREFIX or len(parts) not in (3, 4):
        raise ScenarioError(f"{spec!r}: {usage}")
    kind = parts[1]
    if kind not in KINDS:
        raise ScenarioError(f"{spec!r}: unknown world kind {kind!r} (kinds: {', '.join(KINDS)})")
    if not parts[2].isdigit():
        raise ScenarioError(f"{spec!r}: the seed must be an integer >= 0 ({usage})")
    size = None
    if len(parts) == 4:
        wh = parts[3].lower().split("x")
        if len(wh) != 2 or not all(v.isdigit() for v in wh):
            raise ScenarioError(f"{spec!r}: the size must be WxH, e.g. 40x30 ({usage})")
        size = (int(wh[0]), int(wh[1]))
    return kind, int(parts[2]), size


def generated_source(spec: str) -> str:
    """The scenario file (TOML text) of the world named ``generate:KIND:SEED[:WxH]``: the
    scenario loader parses and checks it like any file."""
    kind, seed, size = parse_generated_name(spec)
    try:
        check_request(kind, seed, size, "plan")
    except ScenarioError as exc:
        raise ScenarioError(f"{spec!r}: {exc}") from None
    return generate(kind, seed, size, "plan").to_toml()




# ---------------------------------------------------------------- layouts


@dataclass
class _Layout:
    """A drawn world: the grid, where the route starts, the cells it must visit (row, col), the
    groups of targets visited together (campus: one per building), and a summary in words."""

    grid: np.ndarray
    start: tuple[int, int]
    targets: list[tuple[int, int]]
    summary: str
    groups: list[_Group] | None = None
    forage_region: np.ndarray | None = None
    """Where random foraging may go (None: anywhere free)."""
    buildings: tuple[tuple[int, int, int, int], ...] = ()


@dataclass
class _Group:
    """Targets visited together (a building): the crop (row0, row1, col0, col1) of the grid
    their tour is planned in, the targets (the first one where the group is entered), and the
    area whose free cells are covered too."""

    crop: tuple[int, int, int, int]
    targets: list[tuple[int, int]]
    area: np.ndarray


def _split(total: int, n: int, lo: int, hi: int, rng: np.random.Generator) -> list[int]:
    """``n`` integers in [lo, hi] summing to ``total`` (assumed feasible), drawn at random."""
    parts = [lo] * n
    extra = total - lo * n
    while extra > 0:
        open_ = [i for i in range(n) if parts[i] < hi]
        i = open_[int(rng.integers(len(open_)))]
        parts[i] += 1
        extra -= 1
    return parts


def _strips(
    length: int, rng: np.random.Generator, edge_corridors: bool | None = None
) -> list[tuple[str, int, int]]:
    """Cut ``length`` cells into alternating zones ('z', 5-12 wide) and corridors ('c', 2-3
    wide), at least two corridors; returns (kind, first cell, width) from 0."""
    zlo, zhi = 5, 12
    best = None
    for _attempt in range(200):
        if edge_corridors is None:
            lead, trail = bool(rng.random() < 0.6), bool(rng.random() < 0.6)
        else:
            lead = trail = edge_corridors
        n_zones = max(1, int(round(length / float(rng.uniform(8.0, 12.0)))))
        for nz in (n_zones, n_zones - 1, n_zones + 1, 1):
            if nz < 1:
                continue
            lt = (True, True) if nz == 1 else (lead, trail)
            nc = nz - 1 + lt[0] + lt[1]
            if nc < 2:
                continue
            widths = [int(v) for v in rng.integers(2, 4, size=nc)]
            rest = length - sum(widths)
            if nz * zlo <= rest <= nz * zhi:
                best = (lt, widths, _split(rest, nz, zlo, zhi, rng))
                break
        if best is not None:
            break
    if best is None:
        raise ScenarioError(f"cannot lay out an office floor {length} BU long")
    (lead, trail), cws, zws = best
    seq: list[tuple[str, int]] = []
    ci = 0
    if lead:
        seq.append(("c", cws[ci]))
        ci += 1
    for k, zw in enumerate(zws):
        seq.append(("z", zw))
        if k < len(zws) - 1 or trail:
            seq.append(("c", cws[ci]))
            ci += 1
    out = []
    pos = 0
    for kind, width in seq:
        out.append((kind, pos, width))
        pos += width
    return out


@dataclass
class _Floor:
    """An office floor drawn into a grid: its rooms' centre cells, its corridor ends on the
    outer wall (possible entrances: side, (row, col) cells of the wall), counts for words."""

    rooms: list[tuple[int, int]]
    entrances: list[tuple[str, list[tuple[int, int]]]]
    corridor_cells: list[tuple[int, int]]
    n_corridors: int
    n_halls: int


def _draw_floor(
    grid: np.ndarray, x0: int, y0: int, w: int, h: int, rng: np.random.Generator,
    edge_corridors: bool | None = None,
) -> _Floor:  # fmt: skip
    """An office floor in the rectangle of ``grid`` (cols x0..x0+w-1, rows y0..y0+h-1), its
    outer wall on the rectangle's border."""
    grid[y0 : y0 + h, x0 : x0 + w] = _GREEN
    xs = _strips(w - 2, rng, edge_corridors)
    ys = _strips(h - 2, rng, edge_corridors)
    ix0, iy0 = x0 + 1, y0 + 1  # interior origin
    corr_cells: list[tuple[int, int]] = []
    entrances: list[tuple[str, list[tuple[int, int]]]] = []
    for kind, pos, width in xs:
        if kind == "c":
            grid[iy0 : iy0 + h - 2, ix0 + pos : ix0 + pos + width] = 0
            cols = list(range(ix0 + pos, ix0 + pos + width))
            entrances.append(("south", [(y0, c) for c in cols]))
            entrances.append(("north", [(y0 + h - 1, c) for c in cols]))
    for kind, pos, width in ys:
        if kind == "c":
            grid[iy0 + pos : iy0 + pos + width, ix0 : ix0 + w - 2] = 0
            rows = list(range(iy0 + pos, iy0 + pos + width))
            entrances.append(("west", [(r, x0) for r in rows]))
            entrances.append(("east", [(r, x0 + w - 1) for r in rows]))
    free = grid[y0 : y0 + h, x0 : x0 + w] == 0
    rr, cc = np.nonzero(free)
    corr_cells = [(int(r) + y0, int(c) + x0) for r, c in zip(rr, cc, strict=True)]
    rooms: list[tuple[int, int]] = []
    n_halls = 0
    for xi, (xk, xp, xw) in enumerate(xs):
        if xk != "z":
            continue
        for yi, (yk, yp, yw) in enumerate(ys):
            if yk != "z":
                continue
            faces = {
                "west": xi > 0,
                "east": xi < len(xs) - 1,
                "south": yi > 0,
                "north": yi < len(ys) - 1,
            }
            n_halls += _draw_zone(grid, ix0 + xp, iy0 + yp, xw, yw, faces, rng, rooms)
    n_corr = sum(k == "c" for k, _, _ in xs) + sum(k == "c" for k, _, _ in ys)
    return _Floor(rooms, entrances, corr_cells, n_corr, n_halls)


def _door(grid: np.ndarray, cells: list[tuple[int, int]], rng: np.random.Generator) -> None:
    """Open a 2-cell door somewhere along ``cells`` (a wall run, in order)."""
    k = int(rng.integers(0, len(cells) - 1))
    for r, c in cells[k : k + 2]:
        grid[r, c] = 0


def _draw_zone(
    grid: np.ndarray, zx: int, zy: int, zw: int, zh: int, faces: dict[str, bool],
    rng: np.random.Generator, rooms: list[tuple[int, int]],
) -> int:  # fmt: skip
    """Rooms (or one hall) in the zone (cols zx.., rows zy..), whose border is wall; doors open
    onto the sides that face a corridor. Returns 1 for a hall, else 0."""
    ix, iy, iw, ih = zx + 1, zy + 1, zw - 2, zh - 2  # interior

    def side_cells(side: str, x_a: int, x_b: int, y_a: int, y_b: int) -> list[tuple[int, int]]:
        if side == "south":
            return [(y_a - 1, c) for c in range(x_a, x_b)]
        if side == "north":
            return [(y_b, c) for c in range(x_a, x_b)]
        if side == "west":
            return [(r, x_a - 1) for r in range(y_a, y_b)]
        return [(r, x_b) for r in range(y_a, y_b)]

    if rng.random() < 0.12 and iw * ih <= 100:
        grid[iy : iy + ih, ix : ix + iw] = 0
        rooms.append((iy + ih // 2, ix + iw // 2))
        for side, open_ in faces.items():
            if open_:
                _door(grid, side_cells(side, ix, ix + iw, iy, iy + ih), rng)
        return 1
    # rows of rooms: two when the zone is deep and both long sides face corridors
    if ih >= 7 and faces["south"] and faces["north"] and rng.random() < 0.8:
        h1 = int(rng.integers(3, ih - 3))
        rows = [(iy, h1, ("south",)), (iy + h1 + 1, ih - h1 - 1, ("north",))]
    else:
        rows = [(iy, ih, tuple(s for s in ("south", "north") if faces[s]))]
    row_rooms: list[list[tuple[int, int, int, int]]] = []
    for ry, rh, long_sides in rows:
        n_max = (iw + 1) // 4
        n_min = max(1, -(-(iw + 1) // 9))
        n = int(rng.integers(n_min, n_max + 1)) if n_max >= n_min else 1
        widths = _split(iw - (n - 1), n, 3, 8, rng) if n > 1 else [iw]
        x = ix
        this_row = []
        for k, rw in enumerate(widths):
            grid[ry : ry + rh, x : x + rw] = 0
            rooms.append((ry + rh // 2, x + rw // 2))
            sides = list(long_sides)
            if k == 0 and faces["west"]:
                sides.append("west")
            if k == len(widths) - 1 and faces["east"]:
                sides.append("east")
            order = [sides[int(i)] for i in rng.permutation(len(sides))]
            for j, side in enumerate(order):
                if j == 0 or rng.random() < 0.25:
                    _door(grid, side_cells(side, x, x + rw, ry, ry + rh), rng)
            if k > 0 and (not sides or rng.random() < 0.25):
                _door(grid, [(r, x - 1) for r in range(ry, ry + rh)], rng)
            this_row.append((x, rw, ry, rh))
            x += rw + 1
        row_rooms.append(this_row)
    if len(row_rooms) == 2:  # now and then a door between a south room and the room north of it
        for x, rw, ry, rh in row_rooms[0]:
            if rng.random() < 0.15:
                _door(grid, [(ry + rh, c) for c in range(x, x + rw)], rng)
    return 0


def _make_rooms(w: int, h: int, rng: np.random.Generator) -> _Layout:
    grid = np.zeros((h, w), dtype=np.int8)
    floor = _draw_floor(grid, 0, 0, w, h, rng)
    start = floor.corridor_cells[int(rng.integers(len(floor.corridor_cells)))]
    summary = (
        f"an office floor of {len(floor.rooms)} rooms ({floor.n_halls} of them open halls) "
        f"off {floor.n_corridors} corridors"
    )
    return _Layout(grid, start, list(floor.rooms), summary)


def _make_maze(w: int, h: int, rng: np.random.Generator) -> _Layout:
    def widths(total: int) -> tuple[list[int], list[int]]:
        ws: list[int] = []
        rest = total - 1
        while rest >= 3:
            ws.append(int(rng.integers(2, min(4, rest - 1) + 1)))
            rest -= ws[-1] + 1
        for i in rng.permutation(len(ws)):
            while rest > 0 and ws[i] < 4:
                ws[i] += 1
                rest -= 1
        starts, pos = [], 1
        for v in ws:
            starts.append(pos)
            pos += v + 1
        return ws, starts

    wx, sx = widths(w)
    hy, sy = widths(h)
    nx, ny = len(wx), len(hy)
    grid = np.full((h, w), _GREEN, dtype=np.int8)
    for i in range(nx):
        for j in range(ny):
            grid[sy[j] : sy[j] + hy[j], sx[i] : sx[i] + wx[i]] = 0

    def open_edge(a: tuple[int, int], b: tuple[int, int]) -> None:
        (i, j), (k, m) = sorted([a, b])
        if k == i + 1:  # east-west neighbours: the wall column between them
            c = sx[i] + wx[i]
            grid[sy[j] : sy[j] + hy[j], c] = 0
        else:
            r = sy[j] + hy[j]
            grid[r, sx[i] : sx[i] + wx[i]] = 0

    # a random spanning tree (growing tree: newest or random cell), then a few extra openings
    seen = {(int(rng.integers(nx)), int(rng.integers(ny)))}
    active = list(seen)
    tree: set[tuple[tuple[int, int], tuple[int, int]]] = set()
    while active:
        k = len(active) - 1 if rng.random() < 0.5 else int(rng.integers(len(active)))
        i, j = active[k]
        nbrs = [
            (a, b)
            for a, b in ((i + 1, j), (i - 1, j), (i, j + 1), (i, j - 1))
            if 0 <= a < nx and 0 <= b < ny and (a, b) not in seen
        ]
        if not nbrs:
            active.pop(k)
            continue
        n = nbrs[int(rng.integers(len(nbrs)))]
        open_edge((i, j), n)
        tree.add(((i, j), n) if (i, j) < n else (n, (i, j)))
        seen.add(n)
        active.append(n)
    others = [
        ((i, j), (a, b))
        for i in range(nx)
        for j in range(ny)
        for a, b in ((i + 1, j), (i, j + 1))
        if a < nx and b < ny and ((i, j), (a, b)) not in tree
    ]
    n_extra = max(1, int(round(0.08 * nx * ny)))
    for k in rng.permutation(len(others))[:n_extra]:
        open_edge(*others[int(k)])
    targets = [(sy[j] + hy[j] // 2, sx[i] + wx[i] // 2) for i in range(nx) for j in range(ny)]
    start = targets[int(rng.integers(len(targets)))]
    summary = (
        f"a maze of {nx} x {ny} corridor cells 2-4 BU wide, a spanning tree and "
        f"{min(n_extra, len(others))} extra openings"
    )
    return _Layout(grid, start, targets, summary)


def _scatter_pillars(
    grid: np.ndarray, region: np.ndarray, count: int, rng: np.random.Generator,
    coloured: float, gap: int = 2,
) -> tuple[int, int]:  # fmt: skip
    """Up to ``count`` pillars (1x1, 1x2, 2x1 or 2x2 blocks) in ``region`` (a mask of cells
    they may cover), ``gap`` free cells from every block and each other; a fraction
    ``coloured`` of them red, blue or yellow. Returns (pillars placed, coloured)."""
    h, w = grid.shape
    placed = n_col = 0
    shapes = [(1, 1)] * 7 + [(1, 2), (2, 1), (2, 2)]
    for _attempt in range(count * 20):
        if placed >= count:
            break
        ph, pw = shapes[int(rng.integers(len(shapes)))]
        r, c = int(rng.integers(0, h - ph + 1)), int(rng.integers(0, w - pw + 1))
        if not region[r : r + ph, c : c + pw].all():
            continue
        r0, r1, c0, c1 = (
            max(r - gap, 0),
            min(r + ph + gap, h),
            max(c - gap, 0),
            min(c + pw + gap, w),
        )
        if grid[r0:r1, c0:c1].any():
            continue
        code = _GREEN
        if rng.random() < coloured:
            code = _MARKER_CODES[int(rng.integers(3))]
            n_col += 1
        grid[r : r + ph, c : c + pw] = code
        placed += 1
    return placed, n_col


def _make_arena(w: int, h: int, rng: np.random.Generator) -> _Layout:
    grid = np.zeros((h, w), dtype=np.int8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = _GREEN
    region = np.zeros_like(grid, dtype=bool)
    region[3 : h - 3, 3 : w - 3] = True
    count = max(2, int(round((w - 2) * (h - 2) / 40)))
    n, n_col = _scatter_pillars(grid, region, count, rng, coloured=0.3)
    free = np.argwhere(grid == 0)
    start = free[int(rng.integers(len(free)))]
    summary = f"an open {w - 2} x {h - 2} BU square with {n} pillars ({n_col} coloured)"
    return _Layout(grid, (int(start[0]), int(start[1])), [], summary)


def _make_campus(w: int, h: int, rng: np.random.Generator) -> _Layout:
    grid = np.zeros((h, w), dtype=np.int8)
    grid[0, :] = grid[-1, :] = grid[:, 0] = grid[:, -1] = _GREEN
    margin, gap = 6, 8
    side = min(w, h)
    b_lo, b_hi = 22, max(24, min(52, side // 3))
    n_target = max(2, min(16, int(round((w - 2) * (h - 2) / 6500))))
    rects: list[tuple[int, int, int, int]] = []
    for _attempt in range(n_target * 60):
        if len(rects) >= n_target:
            break
        bw, bh = (int(v) for v in rng.integers(b_lo, b_hi + 1, size=2))
        if bw > w - 2 * margin or bh > h - 2 * margin:
            continue
        x = int(rng.integers(margin, w - margin - bw + 1))
        y = int(rng.integers(margin, h - margin - bh + 1))
        if all(
            x + bw + gap <= ox or ox + ow + gap <= x or y + bh + gap <= oy or oy + oh + gap <= y
            for ox, oy, ow, oh in rects
        ):
            rects.append((x, y, bw, bh))
    if len(rects) < 2:
        raise ScenarioError(f"cannot place two buildings on a {w} x {h} campus")
    rects.sort(key=lambda r: (r[1], r[0]))
    groups: list[_Group] = []
    doors: list[tuple[int, int]] = []  # one ground cell outside each building's main entrance
    n_rooms = 0
    keep = np.zeros((h, w), dtype=bool)  # no trees here: buildings, paths, entrance aprons
    inside = np.zeros((h, w), dtype=bool)  # the buildings
    for bx, by, bw, bh in rects:
        floor = _draw_floor(grid, bx, by, bw, bh, rng, edge_corridors=False)
        n_rooms += len(floor.rooms)
        keep[max(by - 3, 0) : by + bh + 3, max(bx - 3, 0) : bx + bw + 3] = True
        inside[by : by + bh, bx : bx + bw] = True
        order = [floor.entrances[int(i)] for i in rng.permutation(len(floor.entrances))]
        outside = []
        for side, cells in order[: 2 if len(order) > 1 else 1]:
            for r, c in cells:
                grid[r, c] = 0
            r, c = cells[len(cells) // 2]
            dr, dc = {"south": (-1, 0), "north": (1, 0), "west": (0, -1), "east": (0, 1)}[side]
            outside.append((r + dr, c + dc))
        doors.append(outside[0])
        crop = (max(by - 2, 0), min(by + bh + 2, h), max(bx - 2, 0), min(bx + bw + 2, w))
        area = np.zeros((h, w), dtype=bool)
        area[by : by + bh, bx : bx + bw] = True
        groups.append(_Group(crop, outside + list(floor.rooms), area))
    # tree-free paths from entrance to entrance along a spanning tree of the buildings, plus one
    pts = np.array(doors, dtype=float)
    n = len(doors)
    dist = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
    in_tree, edges = {0}, []
    while len(in_tree) < n:
        best = min(
            ((dist[a, b], a, b) for a in in_tree for b in range(n) if b not in in_tree),
            key=lambda t: t[0],
        )
        edges.append((best[1], best[2]))
        in_tree.add(best[2])
    extra = [(a, b) for a in range(n) for b in range(a + 1, n) if (a, b) not in edges]
    extra = [e for e in extra if (e[1], e[0]) not in edges]
    if extra:
        edges.append(extra[int(rng.integers(len(extra)))])
    for a, b in edges:
        (ra, ca), (rb, cb) = doors[a], doors[b]
        corner = (ra, cb) if rng.random() < 0.5 else (rb, ca)
        for (r0, c0), (r1, c1) in (((ra, ca), corner), (corner, (rb, cb))):
            keep[min(r0, r1) - 2 : max(r0, r1) + 3, min(c0, c1) - 2 : max(c0, c1) + 3] = True
    region = ~keep
    region[:4, :] = region[-4:, :] = region[:, :4] = region[:, -4:] = False
    n_trees, n_col = _scatter_pillars(
        grid, region, int(region.sum() / 60), rng, coloured=0.08, gap=3
    )
    start = doors[0]
    summary = (
        f"a campus of {len(rects)} office buildings ({n_rooms} rooms) on open ground with "
        f"{n_trees} trees ({n_col} coloured) and tree-free paths between the entrances"
    )
    return _Layout(
        grid, start, [], summary, groups=groups, forage_region=~inside, buildings=tuple(rects)
    )


def _add_markers(grid: np.ndarray, rng: np.random.Generator, per: int) -> int:
    """Colour one in ``per`` exposed green cells (at least two) red, blue or yellow."""
    green = grid == _GREEN
    free = grid == 0
    exposed = np.zeros_like(green)
    exposed[1:, :] |= free[:-1, :]
    exposed[:-1, :] |= free[1:, :]
    exposed[:, 1:] |= free[:, :-1]
    exposed[:, :-1] |= free[:, 1:]
    cand = np.argwhere(green & exposed)
    n = min(len(cand), max(2, int(round(len(cand) / per))))
    for k in rng.permutation(len(cand))[:n]:
        r, c = cand[int(k)]
        grid[r, c] = _MARKER_CODES[int(rng.integers(3))]
    return n


# ---------------------------------------------------------------- route planning


class _Planner:
    """Shortest paths between cell centres of the free grid, tours, and pulling into legs."""

    def __init__(self, grid: np.ndarray, params: GeneratorParams) -> None:
        self.params = params
        self.blocked = grid != 0  # (H, W)
        h, w = grid.shape
        free = ~self.blocked
        # distance from each cell centre to the nearest block's boundary (outside the grid
        # counts as blocked)
        padded = np.pad(free, 1, constant_values=False)
        self.clear = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] - 0.5  # (H, W)
        self.index = -np.ones((h, w), dtype=np.int64)
        rr, cc = np.nonzero(free)
        self.index[rr, cc] = np.arange(rr.size)
        self.cells = np.stack([rr, cc], axis=1)  # (N, 2) row, col
        pen = params.wall_cost * np.clip(1.5 - self.clear, 0.0, None)
        src, dst, wts = [], [], []
        for dr, dc in ((0, 1), (1, 0)):
            a = free[: h - dr, : w - dc] & free[dr:, dc:]
            ar, ac = np.nonzero(a)
            src.append(self.index[ar, ac])
            dst.append(self.index[ar + dr, ac + dc])
            wts.append(1.0 + 0.5 * (pen[ar, ac] + pen[ar + dr, ac + dc]))
        n = rr.size
        self.graph = csr_matrix(
            (np.concatenate(wts), (np.concatenate(src), np.concatenate(dst))), shape=(n, n)
        )

    def cells_of(self, nodes: list[int]) -> list[tuple[int, int]]:
        """The (row, col) cells of graph nodes."""
        return [(int(self.cells[k, 0]), int(self.cells[k, 1])) for k in nodes]

    def node(self, cell: tuple[int, int]) -> int:
        k = int(self.index[cell])
        if k < 0:
            raise RuntimeError(f"generator: cell {cell} is not free")
        return k

    def reachable(self, cell: tuple[int, int]) -> np.ndarray:
        """A mask (H, W) of the free cells reachable from ``cell``."""
        d = dijkstra(self.graph, directed=False, indices=self.node(cell), unweighted=True)
        mask = np.zeros(self.blocked.shape, dtype=bool)
        ok = np.isfinite(d)
        mask[self.cells[ok, 0], self.cells[ok, 1]] = True
        return mask

    def lattice_targets(self, region: np.ndarray) -> list[tuple[int, int]]:
        """In each square of side ``target_spacing``, the cell of ``region`` furthest from the
        blocks (the first such in row-major order)."""
        s = self.params.target_spacing
        h, w = region.shape
        out = []
        rows = np.arange(h)
        cols = np.arange(w)
        for r0 in np.arange(0.0, h, s):
            rsel = rows[(rows >= r0) & (rows < r0 + s)]
            for c0 in np.arange(0.0, w, s):
                csel = cols[(cols >= c0) & (cols < c0 + s)]
                if rsel.size == 0 or csel.size == 0:
                    continue
                sub = np.where(region[np.ix_(rsel, csel)], self.clear[np.ix_(rsel, csel)], -1.0)
                k = int(np.argmax(sub))
                if sub.flat[k] >= 0:
                    out.append((int(rsel[k // csel.size]), int(csel[k % csel.size])))
        return out

    def _paths(self, stops: list[tuple[int, int]]) -> tuple[np.ndarray, np.ndarray, list[int]]:
        idx = [self.node(c) for c in stops]
        dist, pred = dijkstra(self.graph, directed=False, indices=idx, return_predecessors=True)
        return dist[:, idx], pred, idx

    @staticmethod
    def _walk(pred_row: np.ndarray, a: int, b: int) -> list[int]:
        """Nodes from a to b (excluding a) along the predecessor row of source a."""
        out = []
        k = b
        while k != a:
            out.append(int(k))
            k = int(pred_row[k])
            if k < 0:
                raise RuntimeError("generator: no path between two tour stops")
        return out[::-1]

    def tour(
        self,
        start: tuple[int, int],
        targets: list[tuple[int, int]],
        groups: list[_Group] | None = None,
    ) -> tuple[list[tuple[int, int]], list[int]]:
        """Cells from ``start`` through every target and back to ``start``, and the indices
        of the cells where a target is reached: the lattice targets of the reachable space
        plus ``targets``; with ``groups``, a tour of each group in turn (the groups ordered as
        a tour) instead."""
        if groups is not None:
            return self._group_tour(start, groups)
        region = self.reachable(start)
        stops = [start] + [t for t in dict.fromkeys(targets + self.lattice_targets(region))]
        stops = [s for s in stops if region[s]]
        stops = list(dict.fromkeys(stops))
        if len(stops) < 2:
            raise RuntimeError("generator: nothing to visit")
        dist, pred, idx = self._paths(stops)
        order = _tour_order(dist, closed=True)
        nodes = [idx[0]]
        anchors = [0]
        for a, b in zip(order[:-1], order[1:], strict=True):
            nodes += self._walk(pred[a], idx[a], idx[b])
            anchors.append(len(nodes) - 1)
        return self.cells_of(nodes), anchors

    def _group_tour(
        self, start: tuple[int, int], groups: list[_Group]
    ) -> tuple[list[tuple[int, int]], list[int]]:
        """Visit every group: the groups in the order of a tour of their entry targets, each
        group's targets (and the lattice targets of its area) as a tour planned in its crop,
        the ways between groups shortest paths over the whole grid."""
        heads = [g.targets[0] for g in groups]
        pts = np.array([start] + heads, dtype=float)
        euclid = np.hypot(*(pts[:, None, :] - pts[None, :, :]).transpose(2, 0, 1))
        order = _tour_order(euclid, closed=True)
        cells: list[tuple[int, int]] = [start]
        anchors = [0]
        for gi in order[1:-1]:
            g = groups[gi - 1]
            cells += self.path(cells[-1], g.targets[0])[1:]
            anchors.append(len(cells) - 1)
            r0, r1, c0, c1 = g.crop
            local = _Planner(self.blocked[r0:r1, c0:c1].astype(np.int8), self.params)
            entry = (g.targets[0][0] - r0, g.targets[0][1] - c0)
            region = local.reachable(entry) & g.area[r0:r1, c0:c1]
            own = [(r - r0, c - c0) for r, c in g.targets]
            stops = list(dict.fromkeys(own + local.lattice_targets(region)))
            reach = local.reachable(entry)
            stops = [s for s in stops if reach[s]]
            dist, pred, idx = local._paths(stops)
            sub = _tour_order(dist, closed=False)
            for a, b in zip(sub[:-1], sub[1:], strict=True):
                walk = local.cells_of(local._walk(pred[a], idx[a], idx[b]))
                cells += [(r + r0, c + c0) for r, c in walk]
                anchors.append(len(cells) - 1)
        cells += self.path(cells[-1], start)[1:]
        anchors.append(len(cells) - 1)
        return cells, anchors

    def path(self, a: tuple[int, int], b: tuple[int, int]) -> list[tuple[int, int]]:
        """The cells of a shortest path from a to b (both included)."""
        if a == b:
            return [a]
        ia, ib = self.node(a), self.node(b)
        _, pred = dijkstra(self.graph, directed=False, indices=ia, return_predecessors=True)
        return [a] + self.cells_of(self._walk(pred, ia, ib))

    def connect(self, cells: list[tuple[int, int]]) -> tuple[list[tuple[int, int]], list[int]]:
        """A chain of free cells joining ``cells`` in order by shortest paths where they are not
        4-neighbours, and the index in the chain of each of ``cells``."""
        out = [cells[0]]
        anchors = [0]
        for c in cells[1:]:
            a = out[-1]
            if c == a:
                continue
            anchors.append(len(out))
            if abs(c[0] - a[0]) + abs(c[1] - a[1]) == 1:
                out.append(c)
                continue
            limit = 4.0 * (abs(c[0] - a[0]) + abs(c[1] - a[1])) + 10.0
            ia, ib = self.node(a), self.node(c)
            d, pred = dijkstra(
                self.graph, directed=False, indices=ia, return_predecessors=True, limit=limit
            )
            if not np.isfinite(d[ib]):
                d, pred = dijkstra(self.graph, directed=False, indices=ia, return_predecessors=True)
            out += self.cells_of(self._walk(pred, ia, ib))
            anchors[-1] = len(out) - 1
        return out, anchors

    def pull(
        self, cells: list[tuple[int, int]], anchors: list[int] | None = None
    ) -> list[tuple[float, float]]:
        """Cell centres along ``cells`` pulled into straight legs that keep ``clearance`` from
        every block (greedy: each leg runs to the furthest cell it can reach in a straight
        line, up to ``max_leg``, and never past the next of the ``anchors``, the indices of
        cells that must stay waypoints). Consecutive cells are 4-neighbours, so a leg of one
        cell always keeps 0.5 BU."""
        pts = np.array([(c + 0.5, r + 0.5) for r, c in cells], dtype=np.float64)  # (T, 2) x, y
        n = len(pts)
        must = np.zeros(n, dtype=bool)
        must[[0, n - 1]] = True
        if anchors:
            must[np.asarray(anchors, dtype=int)] = True
        keep = np.ones(n, dtype=bool)
        keep[1:] = np.any(pts[1:] != pts[:-1], axis=1)
        group = np.cumsum(keep) - 1  # a repeated cell is the kept cell before it
        kept_must = np.zeros(int(keep.sum()), dtype=bool)
        np.logical_or.at(kept_must, group, must)
        pts, must = pts[keep], kept_must
        out = [pts[0]]
        i = 0
        n = len(pts)
        cl = self.params.clearance
        max_leg = self.params.max_leg
        while i < n - 1:
            j = i + 1
            while (
                not must[j]
                and j + 1 < n
                and np.hypot(*(pts[j + 1] - pts[i])) <= max_leg
                and not np.array_equal(pts[j + 1], pts[i])
                and segment_clearance_ok(self.blocked, pts[i], pts[j + 1], cl)
            ):
                j += 1
            out.append(pts[j])
            i = j
        return [(float(x), float(y)) for x, y in out]


def segment_clearance_ok(blocked: np.ndarray, a: np.ndarray, b: np.ndarray, c: float) -> bool:
    """Whether every point of the segment a-b lies at least ``c`` from every blocked cell
    (closed unit squares) and from the grid's outside. Exact: a segment and a square that do
    not meet are nearest at a vertex of one of them."""
    h, w = blocked.shape
    ax, ay = float(a[0]), float(a[1])
    bx, by = float(b[0]), float(b[1])
    if min(ax, bx) < c or min(ay, by) < c or max(ax, bx) > w - c or max(ay, by) > h - c:
        return False
    c0, c1 = max(int(math.floor(min(ax, bx) - c)), 0), min(int(math.floor(max(ax, bx) + c)), w - 1)
    r0, r1 = max(int(math.floor(min(ay, by) - c)), 0), min(int(math.floor(max(ay, by) + c)), h - 1)
    rr, cc = np.nonzero(blocked[r0 : r1 + 1, c0 : c1 + 1])
    if rr.size == 0:
        return True
    lx, ly = (cc + c0).astype(float), (rr + r0).astype(float)  # (K,) lower-left corners
    hx, hy = lx + 1.0, ly + 1.0
    dx, dy = bx - ax, by - ay
    # does the segment meet a square? (slab test, t in [0, 1])
    tlo, thi = np.zeros(rr.size), np.ones(rr.size)
    for p0, d, lo, hi in ((ax, dx, lx, hx), (ay, dy, ly, hy)):
        if abs(d) < 1e-15:
            inside = (lo <= p0) & (p0 <= hi)
            thi = np.where(inside, thi, -1.0)
        else:
            t1, t2 = (lo - p0) / d, (hi - p0) / d
            tlo = np.maximum(tlo, np.minimum(t1, t2))
            thi = np.minimum(thi, np.maximum(t1, t2))
    if np.any(tlo <= thi):
        return False

    def point_box(px: float, py: float) -> np.ndarray:
        ex = np.maximum(np.maximum(lx - px, 0.0), px - hx)
        ey = np.maximum(np.maximum(ly - py, 0.0), py - hy)
        return np.hypot(ex, ey)

    d2 = np.minimum(point_box(ax, ay), point_box(bx, by))
    ll = dx * dx + dy * dy
    for qx, qy in ((lx, ly), (hx, ly), (lx, hy), (hx, hy)):
        t = np.clip(((qx - ax) * dx + (qy - ay) * dy) / ll, 0.0, 1.0) if ll > 0 else 0.0
        d2 = np.minimum(d2, np.hypot(ax + t * dx - qx, ay + t * dy - qy))
    return bool(np.all(d2 >= c))


def _tour_order(dist: np.ndarray, closed: bool) -> list[int]:
    """An order of the stops 0..n-1 starting at 0: back to 0 when ``closed``, else ending
    anywhere. Nearest neighbour, then the best 2-opt move (reversing o[i..j]) while one
    shortens it."""
    n = dist.shape[0]
    left = np.ones(n, dtype=bool)
    left[0] = False
    order = [0]
    for _ in range(n - 1):
        row = np.where(left, dist[order[-1]], np.inf)
        nxt = int(np.argmin(row))
        order.append(nxt)
        left[nxt] = False
    if closed:
        order.append(0)
    o = np.array(order)
    m = len(o)
    # an open tour gets a free end: a virtual stop at distance 0 from every stop
    d = np.zeros((n + 1, n + 1))
    d[:n, :n] = dist
    if not closed:
        o = np.append(o, n)
        m += 1
    i = np.arange(1, m - 1)[:, None]  # (I, 1) first reversed position
    j = np.arange(1, m - 1)[None, :]  # (1, J) last reversed position
    valid = j > i
    for _move in range(50 * m):
        a, b = o[i - 1], o[i]
        c, e = o[j], o[j + 1]
        gain = np.where(valid, d[a, b] + d[c, e] - d[a, c] - d[b, e], 0.0)  # (I, J)
        k = int(np.argmax(gain))
        if gain.flat[k] <= 1e-9:
            break
        ii, jj = int(i.flat[k // gain.shape[1]]), int(j.flat[k % gain.shape[1]])
        o[ii : jj + 1] = o[ii : jj + 1][::-1].copy()
    out = [int(v) for v in o]
    return out if closed else out[:-1]


def _forage_cells(
    planner: _Planner, layout: _Layout, seed: int, params: GeneratorParams, forager: Forager
) -> tuple[list[tuple[int, int]], list[int]]:
    """Cells along RatInABox's random foraging over the open ground, then back to the start,
    and the indices of the cells the rat's path passes every ``forage_spacing`` BU (anchors
    that keep its wander when the cells are pulled into legs)."""
    grid = layout.grid
    # the rat's world: the border walls, the pillars of an arena; on a campus the buildings as
    # solid blocks and no trees (the planned legs step around those)
    if layout.forage_region is None:
        solid = grid
    else:
        solid = np.where(layout.forage_region, 0, _GREEN).astype(np.int8)
        solid[0, :] = solid[-1, :] = solid[:, 0] = solid[:, -1] = _GREEN
    region = planner.reachable(layout.start)
    if layout.forage_region is not None:
        region &= layout.forage_region
    rows, cols = np.nonzero(grid == 0)
    scale = float(min(cols.max() + 1 - cols.min(), rows.max() + 1 - rows.min()))  # BU per m
    length = params.forage_length * math.sqrt(float(region.sum()))
    xy = forager(World(solid), params.clearance, length, scale, seed, params.forage_dt)
    # resample the path by arc length (BU), then to cells
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    at = np.arange(0.0, arc[-1], params.forage_spacing)
    xy = np.stack([np.interp(at, arc, xy[:, 0]), np.interp(at, arc, xy[:, 1])], axis=1)
    cells = np.floor(xy[:, ::-1]).astype(int)  # (T, 2) row, col
    h, w = grid.shape
    ok = (cells[:, 0] >= 0) & (cells[:, 0] < h) & (cells[:, 1] >= 0) & (cells[:, 1] < w)
    cells = cells[ok]
    cells = cells[region[cells[:, 0], cells[:, 1]]]
    seq = [layout.start] + [(int(r), int(c)) for r, c in cells] + [layout.start]
    seq = [c for k, c in enumerate(seq) if k == 0 or c != seq[k - 1]]
    return planner.connect(seq)
