"""The viewer's logic, without any drawing: drive the agent, step the model, keep what is shown.

``ViewerState`` owns one simulated run (the scenario's world, the agent, the eye) and one
Navigator. It turns held arrow keys ("manual control", Sec. 5.3), the scenario's scripted route or
a task controller (Sec. 4.8-4.10) into motion commands, steps the simulation and the model, and
records the true and estimated trajectories. The stepping itself is the one run loop's
(``predinav.session.Session``): this module adds who drives and what is shown. ``display()``
gathers everything the panels draw into one ``DisplayData`` snapshot, read from the model's public
state only. Nothing here imports pygame, so the logic is tested without a window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from predinav.errors import PredinavError
from predinav.evaluation.global_estimate import anchor
from predinav.model.navigator import Estimate, Navigator
from predinav.model.params import NavigatorParams
from predinav.session import DRIVES, Drive, Session, drive_commands, route_sequence
from predinav.sim.agent import Command, Pose, RouteFollower
from predinav.sim.scenario import Scenario
from predinav.sim.simulation import Simulation
from predinav.sim.vision import Observation, VisionParams
from predinav.sim.world import World

if TYPE_CHECKING:
    from predinav.store import MapWriter


class Mode(StrEnum):
    """Who drives the agent."""

    MANUAL = "manual"
    """The arrow keys (the paper's "manual control", Sec. 5.3)."""
    ROUTE = "route"
    """The scenario's scripted route (what the experiments follow; the headless default)."""
    REPEAT = "repeat"
    """The repeat controller (Sec. 4.8)."""
    HOMING = "homing"
    """The homing controller (Sec. 4.9)."""
    SHORTCUT = "shortcut"
    """The shortcut controller toward a selected place cell (Sec. 4.10)."""


TASK_MODES = (Mode.REPEAT, Mode.HOMING, Mode.SHORTCUT)


__all__ = [
    "DRIVES",
    "DisplayData",
    "Drive",
    "Mode",
    "TASK_MODES",
    "ViewerParams",
    "ViewerState",
    "drive_commands",
]


@dataclass(frozen=True)
class ViewerParams:
    """Settings of the viewer (none of them changes the model).

    - ``steps_per_frame``: simulation steps per drawn frame (``+``/``-`` double or halve it).
    - ``max_steps_per_frame``: the cap of ``+``.
    - ``place_activity_window_deg``: half-width of the heading window around the estimated
      heading over which each place cell's Eq. 1 activity is shown. All place cells share the
      head direction cells' frame (docs/interpretation.md, "Place cells"), so the relevant rotation
      is the estimated heading; the window keeps the panel cheap with hundreds of place cells.
    - ``place_activity_budget``: at most this many place cells' activities are recomputed per
      drawn step (the active one and its neighbours first, the others in turn; the rest keep
      their last value), so that the panel stays cheap with hundreds of place cells.
    - ``pick_radius``: BU; a click selects the nearest place cell within it.
    """

    steps_per_frame: int = 1
    max_steps_per_frame: int = 64
    place_activity_window_deg: float = 10.0
    place_activity_budget: int = 8
    pick_radius: float = 1.0

    def __post_init__(self) -> None:
        if not isinstance(self.max_steps_per_frame, int) or self.max_steps_per_frame < 1:
            raise PredinavError(
                f"ViewerParams.max_steps_per_frame must be an int >= 1, "
                f"got {self.max_steps_per_frame!r}"
            )
        if (
            not isinstance(self.steps_per_frame, int)
            or not 1 <= self.steps_per_frame <= self.max_steps_per_frame
        ):
            raise PredinavError(
                f"ViewerParams.steps_per_frame must be an int in 1..{self.max_steps_per_frame}, "
                f"got {self.steps_per_frame!r}"
            )
        if not 0 <= self.place_activity_window_deg <= 180:
            raise PredinavError(
                "ViewerParams.place_activity_window_deg must be in [0, 180], "
                f"got {self.place_activity_window_deg}"
            )
        if not isinstance(self.place_activity_budget, int) or self.place_activity_budget < 1:
            raise PredinavError(
                "ViewerParams.place_activity_budget must be an int >= 1, "
                f"got {self.place_activity_budget!r}"
            )
        if not self.pick_radius > 0:
            raise PredinavError(f"ViewerParams.pick_radius must be > 0, got {self.pick_radius}")


@dataclass(frozen=True, eq=False)
class DisplayData:
    """Everything the panels draw, for one moment (world frame unless said otherwise)."""

    world: World
    label: str
    step: int
    mode: Mode
    paused: bool
    steps_per_frame: int
    context_update: bool
    message: str
    true_pose: np.ndarray
    """(3,) x, y (BU), heading (rad)."""
    fov_deg: float
    ray_angles: np.ndarray
    """(n,) egocentric ray angles (rad)."""
    ray_hits: np.ndarray
    """(n, 2) world hit points (nan: nothing within range)."""
    ray_colours: np.ndarray
    """(n,) CueType of the block each ray hits, -1 for none."""
    polar_depth: np.ndarray
    """(n,) perceived tanh depth d' in [0, 1] (1: nothing seen): the polar view."""
    cue_types: np.ndarray
    """(N,) types of the perceived context's cues."""
    cue_xy: np.ndarray
    """(N, 2) their egocentric positions (BU, x forward, y left)."""
    cue_depth: np.ndarray
    """(N,) their perceived depth d' (as the polar view shows it)."""
    depth_scale: float
    """BU: d' = tanh(d / depth_scale) (Sec. 5.1)."""
    local_estimate: np.ndarray
    """(3,) the model's estimate in the active place cell's frame."""
    global_estimate: np.ndarray
    """(3,) the estimate chained from the first place cell and anchored at the true start."""
    error_bu: float
    error_deg: float
    true_trail: np.ndarray
    """(T, 2) true positions so far."""
    estimate_trail: np.ndarray
    """(T, 2) global estimates so far (nan where none)."""
    cell_ids: np.ndarray
    """(K,) place cell ids, in order of creation."""
    cell_xy: np.ndarray
    """(K, 2) their estimated world positions (nan: not connected to the first one)."""
    edges: np.ndarray
    """(E, 2, 2) graph edges as world segments (between connected place cells)."""
    active_cell: int | None
    selected_cell: int | None
    place_activity: np.ndarray
    """(K,) Eq. 1 activity of each place cell (same order as ``cell_ids``)."""
    grid_activity: np.ndarray
    """(N, N) the primary module's activity; row i = first axis offset i - N//2."""
    grid_lattice: np.ndarray
    """(N*N, 2) world positions of the primary module's cells around the active place cell."""
    grid_best: tuple[int, int] | None
    """Row and column of the most active grid cell."""
    hd_activity: np.ndarray
    """(N_H,) head direction cells' activity; cell k at angle 2 pi k / N_H (model frame)."""
    hd_estimate: float
    """Estimated heading (rad) in the model frame."""
    hd_true: float
    """True heading in the model frame (0 = the heading at the first step)."""
    hd_origin: float
    """The true heading at the first step (rad, world): the model frame's 0 in the world."""
    fps: float = 0.0


@dataclass
class _Trail:
    """Per-step records, doubled when full (preallocated, not appended): true x, y; estimated
    x, y; active place cell (-1: none); 1 when the user or the route drove (not a task)."""

    data: np.ndarray = field(default_factory=lambda: np.full((1024, 6), np.nan))
    n: int = 0

    def add(self, true_xy: np.ndarray, est_xy: np.ndarray, cell: int, driven: bool) -> None:
        if self.n == self.data.shape[0]:
            self.data = np.concatenate([self.data, np.full_like(self.data, np.nan)])
        self.data[self.n, :2] = true_xy
        self.data[self.n, 2:4] = est_xy
        self.data[self.n, 4] = cell
        self.data[self.n, 5] = float(driven)
        self.n += 1

    @property
    def true(self) -> np.ndarray:
        return self.data[: self.n, :2]

    @property
    def estimate(self) -> np.ndarray:
        return self.data[: self.n, 2:4]

    @property
    def driven_cells(self) -> np.ndarray:
        """Active place cell of the steps driven by the user or the route (K,) int."""
        rows = self.data[: self.n]
        return rows[rows[:, 5] == 1.0, 4].astype(int)


class ViewerState:
    """One run as the viewer shows it: the simulation, the Navigator and who drives.

    ``scenario`` is a loaded Scenario; ``seed`` seeds the perception noise. The first context is
    processed at construction, so the first place cell exists before anything moves.
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        seed: int | np.random.Generator = 0,
        vision: VisionParams | None = None,
        params: NavigatorParams | None = None,
        viewer: ViewerParams | None = None,
        mode: Mode = Mode.MANUAL,
        navigator: Navigator | None = None,
        session: Session | None = None,
    ) -> None:
        self.scenario = scenario
        self.viewer = viewer or ViewerParams()
        if session is None:
            if navigator is not None and params is not None:
                raise PredinavError("give ViewerState either a navigator or its params, not both")
            session = Session(Simulation(scenario, vision, seed), navigator, params=params)
        elif navigator is not None or params is not None:
            raise PredinavError("give ViewerState a session, or a navigator or its params")
        self.session = session
        """The run loop this state drives and shows (an existing one: e.g. a Gymnasium
        environment's, to render it)."""
        self.sim = session.sim
        self.navigator = session.navigator
        self.start_pose = session.start_pose
        self.global_estimator = session.global_estimator
        self.mode = Mode(mode)
        self.held: set[Drive] = set()
        self.paused = False
        self.steps_per_frame = self.viewer.steps_per_frame
        self.selected_cell: int | None = None
        self.message = ""
        self.finished = False
        """True when the route or a task has ended (the agent then waits for the keys)."""
        self._follower: RouteFollower | None = None
        self._task = None
        self._trail = _Trail()
        self._display: DisplayData | None = None
        self._display_step = -1
        self._display_key: tuple | None = None
        self._model_part: dict = {}
        self._place_cache: dict[int, float] = {}
        self._place_cursor = 0
        self.step_count = 0
        """Index of the model's last step (the first context is step 0)."""
        self.map_writer: MapWriter | None = None
        session.add_hook(self._after_step)
        if session.started:
            self._after_step(session, session.estimate)
        else:
            self._perceive()
        if self.mode is Mode.ROUTE:
            self.follow_route()

    # what is known ---
    @property
    def true_pose(self) -> Pose:
        return self.sim.true_pose

    @property
    def observation(self) -> Observation:
        """The last view (what the model was given, and what the panels draw)."""
        return self.session.observation

    @property
    def estimate(self) -> Estimate:
        """The model's last estimate."""
        return self.session.estimate

    @property
    def global_pose(self) -> np.ndarray:
        """The last estimate in the world, chained from the first place cell (NaN: none)."""
        return self.session.global_pose

    @property
    def context_update(self) -> bool:
        """Whether place cells add newly seen cues to their context (end of Sec. 4.4)."""
        return self.navigator.context_update

    def errors(self) -> tuple[float, float]:
        """Position (BU) and heading (deg) error of the global estimate against ground truth."""
        return self.session.errors()

    # controls ---
    def press(self, drive: Drive) -> None:
        """An arrow key went down: manual control takes over from the route or a task."""
        self.held.add(Drive(drive))
        if self.mode is not Mode.MANUAL:
            self._set_mode(Mode.MANUAL, "manual control")

    def release(self, drive: Drive) -> None:
        self.held.discard(Drive(drive))

    def toggle_pause(self) -> None:
        self.paused = not self.paused

    def faster(self) -> None:
        self.steps_per_frame = min(self.steps_per_frame * 2, self.viewer.max_steps_per_frame)

    def slower(self) -> None:
        self.steps_per_frame = max(self.steps_per_frame // 2, 1)

    def set_context_update(self, on: bool) -> None:
        """Switch the place cells' context update (Sec. 5.5 runs with it off)."""
        self.navigator.context_update = bool(on)
        self.message = f"context update {'on' if on else 'off'}"

    def toggle_context_update(self) -> None:
        self.set_context_update(not self.context_update)

    def follow_route(self) -> None:
        """Drive along the scenario's scripted route from where the agent stands."""
        self._follower = self.sim.route_follower()
        self._set_mode(Mode.ROUTE, "following the scenario's route")

    def start_task(self, mode: Mode) -> bool:
        """Start the repeat, homing or shortcut controller; False (and a message) if it cannot."""
        from predinav.viewer.tasks import TaskUnavailable, make_task

        mode = Mode(mode)
        if mode not in TASK_MODES:
            raise PredinavError(f"{mode} is not a task (tasks: {', '.join(TASK_MODES)})")
        if mode is Mode.SHORTCUT and self.selected_cell is None:
            self.message = "shortcut: click a place cell first (the goal)"
            return False
        try:
            self._task = make_task(mode, self)
        except TaskUnavailable as exc:
            self.message = str(exc)
            return False
        goal = f" to place cell {self.selected_cell}" if mode is Mode.SHORTCUT else ""
        self._set_mode(mode, f"{mode}{goal}")
        return True

    def select_cell_at(self, xy: np.ndarray | tuple[float, float]) -> int | None:
        """Select the place cell whose estimated world position is nearest to ``xy`` (BU)."""
        positions = self.global_estimator.world_cell_positions(self.navigator.graph)
        best, best_d = None, self.viewer.pick_radius
        for cid, p in positions.items():
            d = float(np.hypot(p[0] - xy[0], p[1] - xy[1]))
            if d <= best_d:
                best, best_d = cid, d
        self.selected_cell = best
        self.message = "no place cell there" if best is None else f"goal: place cell {best}"
        return best

    def select_cell(self, cell_id: int | None) -> None:
        """Select a place cell by id (the goal of S), or none."""
        if cell_id is not None and cell_id not in self.navigator.graph:
            raise PredinavError(f"no place cell {cell_id} in the graph")
        self.selected_cell = cell_id
        self.message = "no goal" if cell_id is None else f"goal: place cell {cell_id}"

    def _set_mode(self, mode: Mode, message: str) -> None:
        self.mode = mode
        self.finished = False
        self.message = message
        if mode is not Mode.ROUTE:
            self._follower = None
        if mode not in TASK_MODES:
            self._task = None

    # stepping ---
    def commands(self) -> list[Command]:
        """The commands of the next step, from the current driver (empty: nothing to do)."""
        if self.mode is Mode.MANUAL:
            return drive_commands(self.held, self.sim.agent.speed, self.sim.agent.turn_rate)
        if self.mode is Mode.ROUTE:
            assert self._follower is not None
            command = self._follower.next_command(self.true_pose)
            if command is None:
                self._finish("route done")
                return []
            return [command]
        assert self._task is not None
        command = self._task.next_command()
        if command is None:
            self._finish(f"{self.mode}: {self._task.outcome()}")
            return []
        return [command]

    def _finish(self, message: str) -> None:
        self.mode = Mode.MANUAL
        self._follower = None
        self._task = None
        self.finished = True
        self.message = message

    def step(self) -> bool:
        """One simulation step: apply the driver's commands, observe, step the model.

        Returns False (and changes nothing) when there is nothing to do.
        """
        commands = self.commands()
        if not commands:
            return False
        for command in commands:
            self.sim.apply(command)
        self._perceive()
        return True

    def advance(self) -> int:
        """One frame's worth of steps (none when paused); returns how many were made."""
        if self.paused:
            return 0
        done = 0
        for _ in range(self.steps_per_frame):
            if not self.step():
                break
            done += 1
        return done

    def refresh(self) -> None:
        """Observe and step the model once, after the agent was moved from outside."""
        self._perceive()

    def route_sequence(self) -> list[int]:
        """The place cells the agent went through while the arrow keys or the route drove it,
        in order, without repeats and with back-and-forth switches collapsed (what R and H
        follow)."""
        return route_sequence(self._trail.driven_cells)

    def _perceive(self) -> None:
        if self._task is not None:
            with self._task.stepping():
                self.session.perceive()
        else:
            self.session.perceive()

    def _after_step(self, session: Session, est: Estimate) -> None:
        """The session's step hook: the map file, the trails."""
        self.step_count = est.step
        if self.map_writer is not None:
            self.map_writer.after_step(self.navigator, est)
        p = self.sim.true_pose
        cell = -1 if est.place_cell is None else int(est.place_cell)
        self._trail.add(np.array([p.x, p.y]), self.global_pose[:2], cell, self._task is None)

    # the map file (predinav.store) ---
    def attach_map(self, writer: MapWriter) -> None:
        """Commit every later step to a map (``--map``): new place cells, edges, contexts."""
        self.map_writer = writer
        writer.after_step(self.navigator, self.estimate)

    def save_map(self, path: str | Path | None = None) -> Path:
        """Ctrl+S: commit the whole graph and the pose state now.

        With no map attached yet, a new map file is created at ``path`` and attached, so that
        later steps are committed to it as well.
        """
        from predinav.store import MapStore, navigator_state

        if self.map_writer is None:
            if path is None:
                raise PredinavError("no map file to save to: give one (--map FILE)")
            store = MapStore.create(Path(path), self.navigator.params)
            writer = store.writer()
            writer.owns_store = True
            self.map_writer = writer
        writer = self.map_writer
        writer.sync(self.navigator.graph, navigator_state(self.navigator))
        out = writer.store.path
        self.message = f"map saved: {out} ({len(self.navigator.graph)} place cells)"
        return Path(out)

    def close(self) -> None:
        """Commit and close the map, if one is attached."""
        if self.map_writer is not None:
            writer, self.map_writer = self.map_writer, None
            writer.close(self.navigator)

    # what is shown ---
    def display(self) -> DisplayData:
        """The snapshot the panels draw (recomputed only after a step or a control change)."""
        key = (
            self.step_count,
            self.mode,
            self.paused,
            self.steps_per_frame,
            self.context_update,
            self.message,
            self.selected_cell,
        )
        if self._display is not None and self._display_key == key:
            return self._display
        if self._display is None or self._display_step != self.step_count:
            self._model_part = self._model_display()
        model = self._model_part
        self._display_step = self.step_count
        self._display_key = key
        obs = self.observation
        pose = self.true_pose
        vp = self.sim.vision
        ctx = obs.context
        dist = np.hypot(ctx.xy[:, 0], ctx.xy[:, 1]) if len(ctx) else np.zeros(0)
        err_bu, err_deg = self.errors()
        self._display = DisplayData(
            world=self.sim.world,
            label=self.scenario.label,
            step=self.step_count,
            mode=self.mode,
            paused=self.paused,
            steps_per_frame=self.steps_per_frame,
            context_update=self.context_update,
            message=self.message,
            true_pose=np.array([pose.x, pose.y, pose.heading]),
            fov_deg=vp.fov_deg,
            ray_angles=obs.scan.angles,
            ray_hits=obs.scan.hit_xy,
            ray_colours=obs.scan.colours,
            polar_depth=obs.polar_depth,
            cue_types=ctx.types,
            cue_xy=ctx.xy,
            cue_depth=np.tanh(dist / vp.depth_scale),
            depth_scale=vp.depth_scale,
            local_estimate=np.array(
                [self.estimate.position[0], self.estimate.position[1], self.estimate.heading]
            ),
            global_estimate=self.global_pose.copy(),
            error_bu=err_bu,
            error_deg=err_deg,
            true_trail=self._trail.true,
            estimate_trail=self._trail.estimate,
            selected_cell=self.selected_cell,
            hd_true=float(np.mod(pose.heading - self.start_pose[2], 2 * math.pi)),
            hd_origin=float(self.start_pose[2]),
            **model,
        )
        return self._display

    def _place_activities(self, ids: np.ndarray) -> np.ndarray:
        """Eq. 1 activity of the place cells (K,) for the last context, over the heading window.

        At most ``place_activity_budget`` are recomputed per call: the active place cell, its
        neighbours, then the others in turn; the rest keep their last value.
        """
        nav = self.navigator
        ctx = nav.context
        cache = self._place_cache
        if ctx.is_empty or not ids.size:
            return np.array([cache.get(int(c), 0.0) for c in ids])
        _, headings = nav.head_direction.window(nav.heading, self.viewer.place_activity_window_deg)
        budget = self.viewer.place_activity_budget
        first: list[int] = []
        if nav.active_id is not None:
            first = [nav.active_id, *nav.graph.neighbours(nav.active_id)]
        order = [int(c) for c in ids]
        start = self._place_cursor % len(order)
        rest = [c for c in order[start:] + order[:start] if c not in first]
        todo = (first + rest)[:budget]
        cache.update(nav.place_cell_activities(todo, headings))
        self._place_cursor = start + max(0, len(todo) - len(first))
        return np.array([cache.get(c, 0.0) for c in order])

    def _model_display(self) -> dict:
        """The model's part of the display: graph, activities (public state only)."""
        nav = self.navigator
        graph = nav.graph
        ids = np.array(graph.ids, dtype=int)
        positions = self.global_estimator.world_cell_positions(graph)
        cell_xy = np.full((ids.size, 2), np.nan)
        for k, cid in enumerate(ids):
            if int(cid) in positions:
                cell_xy[k] = positions[int(cid)]
        segments = [
            (positions[a], positions[b])
            for a, b, _ in graph.edges()
            if a in positions and b in positions
        ]
        edges = np.array(segments, dtype=float).reshape(-1, 2, 2)
        active = nav.active_id
        place_activity = self._place_activities(ids)
        grid = np.asarray(nav.grid_activity, float)
        best = None
        if grid.size and np.max(grid) > 0:
            r, c = np.unravel_index(int(np.argmax(grid)), grid.shape)
            best = (int(r), int(c))
        lattice = np.full((grid.size, 2), np.nan)
        if active is not None and active in positions:
            offsets = nav.primary.offsets  # (N*N, 2) BU in the place cell's frame
            here = self.global_estimator.cell_positions(graph)[active] + offsets
            lattice = anchor(self.start_pose, here, np.zeros(here.shape[0]))[:, :2]
        return {
            "cell_ids": ids,
            "cell_xy": cell_xy,
            "edges": edges,
            "active_cell": active,
            "place_activity": place_activity,
            "grid_activity": grid,
            "grid_lattice": lattice,
            "grid_best": best,
            "hd_activity": np.asarray(nav.head_direction_activity, float),
            "hd_estimate": float(np.mod(nav.heading, 2 * math.pi)),
        }
