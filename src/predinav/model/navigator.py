"""The Navigator: head direction, place and grid cells working together (Sec. 3.3, 4.4-4.7).

``Navigator.step(context)`` takes what the agent sees now (an egocentric Context) and returns the
pose estimate in the active place cell's frame. It never sees ground truth and never imports the
simulator: contexts are its only input, so real sensors can feed it as well.

A step reads as four stages, each a method of its own:
1. ``_predict``: the pose after repeating the last estimated movement (Sec. 3.3, "predictive"),
   or the last forward speed along the heading (``NavigatorParams.motion_model``);
2. ``_measure``: Eq. 2 around the prediction in the active place cell, over a window of head
   direction cells and of grid cells, 3 x 3 barycenter, refinement; when the match quality
   drops, optionally again over every head direction cell (``wide_search_ratio``);
3. ``_filter``: an alpha-beta filter of the measured pose around the prediction, and the movement
   the next prediction repeats;
4. ``_upkeep``: newly seen cues join the active place cell's context (Sec. 4.4; the runtime switch
   ``context_update``, off in Sec. 5.5), and with ``all_round`` those of the place cells around
   the agent that localise the view where their links put it (``PlaceCellParams.all_round``);
   a closer neighbour becomes active, or is disconnected if
   its activity is negative (Sec. 4.7; ``inhibit_switching`` restricts which); at a border cell
   (Sec. 4.5) a known place cell is recognised (Sec. 4.6: gated by the estimated position,
   confirmed by the grid match; the runtime switch ``recognition``) or a new one is created,
   linked to the active one; with ``NavigatorParams.renew_quality``, also where the view has
   left the active place cell's context (a real robot turning on the spot). With
   ``GraphParams.refine_steps``, the steps after a creation also match the view in the new
   place cell's parent (``_refine_frame``, between the filter and the upkeep) and then
   re-anchor the new frame where those views put it.

The defaults are the paper's model with three additions (a place cell made after a turn,
``NavigatorParams.renew_turn_deg``, refined frames, and lost and found with its continuity test,
``RelocalisationParams``); ``NavigatorParams.paper()`` leaves them out. The options for real
range sensors are off by default (``predinav.experiments.killian.building_params`` turns them on
for a laser in a building).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np

from predinav.context import Context
from predinav.errors import ContextError
from predinav.model.fusion import FilterState, SelfMotionFilter
from predinav.model.graph import NavigationGraph
from predinav.model.grid_module import GridModule, ModuleMatch, ScorerFactory
from predinav.model.head_direction import HeadDirectionCells, wrap_angle
from predinav.model.map_relaxation import MapRelaxation, link_information
from predinav.model.params import NavigatorParams, ParameterError
from predinav.model.place_cell import PlaceCell
from predinav.model.posegraph import se2_compose, se2_relative
from predinav.model.recognition import PlaceRecognizer, RecognitionParams
from predinav.self_motion import SelfMotion, SelfMotionError

SwitchFilter = Callable[[int], "set[int] | None"]
"""Given the active place cell, the neighbours tracking may switch to (None: all of them)."""


class Event(StrEnum):
    """What happened during a step."""

    CREATED = "created"
    """A new place cell was created (the first one, or at a border cell, Sec. 4.5)."""
    RECOGNISED = "recognised"
    """A known place cell was recognised at a border cell and linked (Sec. 4.6, loop closure)."""
    SWITCHED = "switched"
    """A closer neighbour became the active place cell (Sec. 4.7)."""
    LINK_REMOVED = "link_removed"
    """A neighbour with negative activity when approached was disconnected (Sec. 4.7)."""
    NO_ESTIMATE = "no_estimate"
    """Nothing could be matched (empty context): the estimate is the prediction."""
    LOST = "lost"
    """The view stopped fitting where the model thought it was (``RelocalisationParams``): a new
    place cell, linked to nothing, carries the tracking while the rest of the map is searched."""
    RELOCALISED = "relocalised"
    """While lost, a known place cell was confirmed and became the active one (``linked``)."""
    DEAD_RECKONED = "dead_reckoned"
    """No view was fused (none seen, none matched, or the match was refused): the estimate is
    the self-motion applied to the last one (path integration)."""


@dataclass(frozen=True)
class Estimate:
    """The model's output for one step."""

    step: int
    """Index of the step (0 for the first context)."""
    position: np.ndarray
    """Position (2,) in BU in the active place cell's frame (allocentric-aligned)."""
    heading: float
    """Heading in rad, (-pi, pi], in the head direction cells' allocentric frame (0 = the
    heading at the first step)."""
    place_cell: int | None
    """Id of the active place cell (None before the first place cell exists)."""
    events: tuple[Event, ...]
    quality: float
    """Grid match quality: Eq. 5 activity per observed cue at the estimate (0 when none)."""
    linked: int | None = None
    """The place cell linked this step: the recognised one, or the new one."""
    previous_place_cell: int | None = None
    """The active place cell before this step."""
    lost: bool = False
    """Whether the model is lost after this step (it has not found its place again yet)."""
    covariance: np.ndarray | None = None
    """Covariance (3, 3) of (x, y, heading) in the active place cell's frame, when the step was
    given a self-motion (None otherwise: the paper's model keeps no uncertainty)."""

    @property
    def has_estimate(self) -> bool:
        """Whether there is an estimate (a match, or dead reckoning on a self-motion)."""
        return Event.NO_ESTIMATE not in self.events


@dataclass(frozen=True)
class LostState:
    """What the lost-and-found search carries from one step to the next
    (``RelocalisationParams``): kept with a saved map, so that a model saved while lost and
    resumed where it was is still lost, and no run on the map takes a lost fragment's place
    cells for the map's.

    The hypotheses being followed and a closure waiting for confirmation are not kept: a
    resumed search gathers its candidates again from the next view."""

    lost: bool = False
    """Whether the model is lost (``Event.LOST`` without ``Event.RELOCALISED`` since)."""
    travel: float = 0.0
    """Distance travelled while lost (BU), against ``RelocalisationParams.max_lost_travel``."""
    fragment: frozenset[int] = frozenset()
    """The place cells made since getting lost (their frames are not the map's yet)."""
    abandoned: frozenset[int] = frozenset()
    """Place cells of fragments already left: never recognised, never a relocalisation."""
    recent_quality: float | None = None
    """The running mean of the match quality that a surprise is measured against."""
    surprises: int = 0
    """Surprising steps in a row so far."""
    doubts: int = 0
    """Doubtful steps in a row so far."""

    def __post_init__(self) -> None:
        if not isinstance(self.lost, bool):
            raise ContextError(f"LostState.lost must be a bool, got {self.lost!r}")

        def number(v: object) -> bool:
            return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

        t = self.travel
        if not (number(t) and t >= 0.0):
            raise ContextError(f"LostState.travel must be a finite number >= 0, got {t!r}")
        q = self.recent_quality
        if q is not None and not (number(q) and q >= 0.0):
            raise ContextError(f"LostState.recent_quality must be a number >= 0 or None, got {q!r}")
        for name in ("fragment", "abandoned"):
            ids = getattr(self, name)
            if isinstance(ids, str | bytes) or not hasattr(ids, "__iter__"):
                raise ContextError(f"LostState.{name} must be a set of place cell ids, got {ids!r}")
            ids = frozenset(ids)
            if not all(isinstance(i, int) and not isinstance(i, bool) and i >= 0 for i in ids):
                raise ContextError(f"LostState.{name} must hold place cell ids (ints >= 0)")
            object.__setattr__(self, name, ids)
        for name in ("surprises", "doubts"):
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 0:
                raise ContextError(f"LostState.{name} must be an integer >= 0, got {v!r}")
        if self.fragment & self.abandoned:
            raise ContextError("LostState: a place cell cannot be in the fragment and abandoned")
        if self.fragment and not self.lost:
            raise ContextError("LostState: a fragment without being lost")

    @property
    def fresh(self) -> bool:
        """Whether this is a fresh Navigator's state (nothing to keep)."""
        return self == LostState()


@dataclass(frozen=True, eq=False)
class ViewWatch:
    """The continuity watch of lost and found (``RelocalisationParams.continuity_quality``):
    the last step's view and pose, and what the views matched in the views before them have
    shown since they stopped fitting. Kept with a saved map, so that a resumed run judges its
    next surprise as the uninterrupted one would."""

    types: np.ndarray
    """The last step's view: cue types (N,)."""
    xy: np.ndarray
    """Its cues (N, 2), egocentric."""
    heading: float
    """The heading it was seen at, in ``cell``'s frame."""
    position: tuple[float, float]
    """The position it was seen at, in ``cell``'s frame."""
    cell: int
    """The active place cell then."""
    lowest: float = 1.0
    """The lowest quality of a view matched in the one before since the watch began (1: no
    watch under way)."""
    pose: tuple[float, float, float] | None = None
    """The last such match: the view's pose (x, y, heading) relative to the view before it."""

    def __post_init__(self) -> None:
        def finite(v: object) -> bool:
            return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

        try:
            context = Context(self.types, self.xy)
        except ContextError as exc:
            raise ContextError(f"ViewWatch: the view: {exc}") from None
        object.__setattr__(self, "types", context.types)
        object.__setattr__(self, "xy", context.xy)
        if not finite(self.heading):
            raise ContextError(f"ViewWatch.heading must be a finite number, got {self.heading!r}")
        for name, n in (("position", 2), ("pose", 3)):
            v = getattr(self, name)
            if v is None and name == "pose":
                continue
            if len(v) != n or not all(map(finite, v)):
                raise ContextError(f"ViewWatch.{name} must be {n} finite numbers, got {v!r}")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if not isinstance(self.cell, int) or isinstance(self.cell, bool) or self.cell < 0:
            raise ContextError(f"ViewWatch.cell must be a place cell id, got {self.cell!r}")
        if not (finite(self.lowest) and 0.0 <= self.lowest <= 1.0):
            raise ContextError(f"ViewWatch.lowest must be in [0, 1], got {self.lowest!r}")


class Navigator:
    """The navigation model of Sec. 3-4, fed by contexts only."""

    def __init__(
        self,
        params: NavigatorParams | None = None,
        scorer_factory: ScorerFactory | None = None,
    ) -> None:
        self.params = params or NavigatorParams()
        self.head_direction = HeadDirectionCells(self.params.head_direction)
        self.modules = tuple(GridModule(mp, scorer_factory) for mp in self.params.grid_modules)
        self.graph = NavigationGraph(self.params.place_cell)
        self._primary = self.params.primary_module
        self._active: int | None = None
        self._pos = np.zeros(2)
        self._heading = 0.0
        self._vel = np.zeros(2)
        self._omega = 0.0
        self._t = -1
        self._context = Context.empty()
        self._match: ModuleMatch | None = None
        self.module_matches: tuple[ModuleMatch | None, ...] = tuple(None for _ in self.modules)
        """Each module's latest match (the primary one drives the estimate)."""
        self._context_update = bool(self.params.place_cell.context_update)
        self._all_round = bool(self.params.place_cell.all_round)
        self._around: tuple[tuple[int, int | None], np.ndarray, np.ndarray] | None = None
        """(graph version, active id), the ids and the positions (relative to the active place
        cell) of the place cells the graph connects to it: the all-round update's candidates."""
        self._recognition = bool(self.params.graph.recognition)
        self._switch_filter: SwitchFilter | None = None
        self._hd_activity: tuple[int, np.ndarray] | None = None
        self._relocalise = bool(self.params.relocalisation.enabled)
        self._relax = bool(self.params.relaxation.enabled)
        self._map: MapRelaxation | None = None
        self._recent_quality: float | None = None
        self._surprises = 0
        self._doubts = 0
        self._lost = False
        self._twin_look = -(10**9)
        """The step of the last wider look for a twin while lost."""
        self._lost_travel = 0.0
        """BU travelled while lost (the fragments' own estimates) since ``Event.LOST``."""
        self._last_view: _LastView | None = None
        """The last step's view and pose (``RelocalisationParams.continuity_quality``)."""
        self._continuity: tuple[float, np.ndarray | None] = (1.0, None)
        """Since the views stopped fitting where the model is, the lowest quality of a view
        matched in the view before it, and the pose the last such match gave."""
        self._predicted: tuple[np.ndarray, float] = (np.zeros(2), 0.0)
        """This step's predicted pose, in the active place cell's frame."""
        self._renew_now = False
        """The upkeep of this step makes a new place cell: the view has left the context."""
        self._fragment: set[int] = set()
        self._abandoned: set[int] = set()
        """Place cells of lost fragments already left: their frames are not the map's."""
        self._hypotheses: list[_Hypothesis] = []
        """While lost: the places of the map the view may be in, followed as the agent moves."""
        self._pending: _PendingClosure | None = None
        """A recognised place cell waiting for ``GraphParams.closure_steps`` confirmations."""
        self._refining: _FrameRefinement | None = None
        """A new place cell whose frame is being measured from its parent's
        (``GraphParams.refine_steps``)."""
        self._turn_from: tuple[int, float] | None = None
        """(active place cell, heading there) at its first upkeep: ``renew_turn_deg``'s origin."""
        self._wide_next = True
        """The next match searches ``tracking_radius``, not ``steady_radius`` (see ``_measure``)."""
        self._recognizer: PlaceRecognizer | None = None
        self._indexed: dict[int, int] = {}
        self._fused = False
        """Whether this step fuses a self-motion (set by ``step``)."""
        self._ekf = SelfMotionFilter(
            self.params.fusion, self.primary.params.spacing, self.head_direction.params.n_cells
        )
        """The fused pose's covariance and the sensor's calibration (``FusionParams``)."""

    # read-only state --------------------------------------------------------------------------
    @property
    def primary(self) -> GridModule:
        """The module with the smallest spacing: it drives border events (Sec. 4.5)."""
        return self.modules[self._primary]

    @property
    def active_place_cell(self) -> PlaceCell | None:
        return None if self._active is None else self.graph[self._active]

    @property
    def active_id(self) -> int | None:
        return self._active

    @property
    def position(self) -> np.ndarray:
        """Estimated position (2,) in the active place cell's frame."""
        return self._pos.copy()

    @property
    def heading(self) -> float:
        """Estimated heading (rad) in the allocentric frame."""
        return float(wrap_angle(self._heading))

    @property
    def velocity(self) -> np.ndarray:
        """The last estimated movement per step (2,), the motion prediction's extrapolation."""
        return self._vel.copy()

    @property
    def omega(self) -> float:
        """The last estimated turn per step (rad)."""
        return float(self._omega)

    @property
    def measured(self) -> bool:
        """Whether the last step's view was matched in the active place cell: then the next
        step searches ``GridModuleParams.steady_radius``, else ``tracking_radius``."""
        return not self._wide_next

    @property
    def step_index(self) -> int:
        """How many contexts ``step`` has processed, minus one (-1 before the first)."""
        return int(self._t)

    @property
    def context(self) -> Context:
        """The last context given to ``step``."""
        return self._context

    @property
    def grid_activity(self) -> np.ndarray:
        """Activity (N, N) of the primary module's cells at the estimated heading, for display."""
        if self._active is None or self._context.is_empty:
            return np.zeros((self.primary.params.size,) * 2)
        return self.primary.full_activity(self._context.types, self._context.xy, self._heading)

    @property
    def head_direction_activity(self) -> np.ndarray:
        """Activity (N_H,) of every head direction cell at the estimated position, for display:
        Eq. 5 at all N_H headings, computed on first request after a step and kept for it."""
        hd = self.head_direction
        if self._active is None or self._context.is_empty:
            return np.zeros(hd.params.n_cells)
        if self._hd_activity is None or self._hd_activity[0] != self._t:
            act = self.primary.score(
                self._context.types, self._context.xy, hd.angles, self._pos[None]
            )
            self._hd_activity = (self._t, act[:, 0].copy())
        return self._hd_activity[1].copy()

    def place_cell_activities(
        self, ids: list[int] | None = None, headings: np.ndarray | None = None
    ) -> dict[int, float]:
        """Eq. 1 activity of place cells (all by default) for the last context, maximised over
        ``headings`` (rad; default: every head direction cell). The view's own Eq. 4 is computed
        once for them all."""
        angles = self.head_direction.angles if headings is None else headings
        chosen = self.graph.ids if ids is None else ids
        s_obs: dict[float, float] = {}
        out: dict[int, float] = {}
        for i in chosen:
            pc = self.graph[i]
            alpha = pc.params.alpha
            if alpha not in s_obs:
                s_obs[alpha] = pc.observed_similarity(self._context)
            out[i] = pc.activity(self._context, angles, observed_self_similarity=s_obs[alpha])[0]
        return out

    def place_cell_position(self, cell_id: int) -> np.ndarray | None:
        """A place cell's position relative to the agent (allocentric-aligned) through the
        shortest sequence of the graph, or None when it is not connected (Sec. 4.10)."""
        if self._active is None:
            return None
        mp = self.map_relaxation
        if mp is not None and mp.in_map(self._active):
            # the relaxed poses (in the map frame), seen from the active place cell's frame
            pose = mp.pose(cell_id)
            if pose is None:
                return None
            return se2_relative(mp.pose(self._active), pose)[:2] - self._pos
        rel = self.graph.relative_position(self._active, cell_id)
        return None if rel is None else rel - self._pos

    def egocentric_position(self, cell_id: int) -> np.ndarray | None:
        """Eq. 3: the place cell's position in the agent's egocentric frame (x forward, y left)."""
        rel = self.place_cell_position(cell_id)
        if rel is None:
            return None
        c, s = np.cos(-self._heading), np.sin(-self._heading)
        return np.array([c * rel[0] - s * rel[1], s * rel[0] + c * rel[1]])

    def set_pose(
        self,
        place_cell: int,
        position: np.ndarray,
        heading: float,
        *,
        velocity: np.ndarray | None = None,
        omega: float = 0.0,
        step: int | None = None,
        measured: bool = False,
    ) -> None:
        """Make ``place_cell`` active with the agent at ``position`` (its frame) and ``heading``:
        for starting from a known place of a loaded map. The motion prediction is reset, unless
        ``velocity``/``omega`` (and the step counter ``step``) restore a saved one; ``measured``
        restores a saved ``Navigator.measured`` (a pose placed from outside is not one the view
        has measured in this frame)."""
        self.graph[place_cell]  # noqa: B018 - validates the id
        pos = np.asarray(position, float).reshape(2)
        vel = np.zeros(2) if velocity is None else np.asarray(velocity, float).reshape(2)
        finite = np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))
        if not (finite and np.isfinite(heading) and np.isfinite(omega)):
            raise ContextError(
                f"set_pose needs a finite pose, got {pos.tolist()}, {heading!r}, "
                f"velocity {vel.tolist()}, omega {omega!r}"
            )
        # placed by whoever knows where the agent is
        self._take_place(place_cell, pos, heading, vel, omega)
        self._wide_next = not measured
        if step is not None:
            self._t = int(step)

    # runtime switches and hooks ------------------------------------------------------------------
    @property
    def context_update(self) -> bool:
        """Whether the active place cell adds newly seen cues to its context (end of Sec. 4.4).
        Starts as ``params.place_cell.context_update``; Sec. 5.5 switches it off during a run."""
        return self._context_update

    @context_update.setter
    def context_update(self, enabled: bool) -> None:
        self._context_update = _as_switch("context_update", enabled)

    @property
    def all_round(self) -> bool:
        """Whether the context update also grows the contexts of the place cells around the
        agent (``PlaceCellParams.all_round``; only while ``context_update`` is on). Starts as
        ``params.place_cell.all_round``."""
        return self._all_round

    @all_round.setter
    def all_round(self, enabled: bool) -> None:
        self._all_round = _as_switch("all_round", enabled)

    @property
    def recognition(self) -> bool:
        """Whether border cells try to recognise a known place cell (Sec. 4.6) before creating
        one. Starts as ``params.graph.recognition``."""
        return self._recognition

    @recognition.setter
    def recognition(self, enabled: bool) -> None:
        self._recognition = _as_switch("recognition", enabled)
        if not self._recognition:
            self._pending = None  # a waiting closure is a recognition too

    @property
    def relocalisation(self) -> bool:
        """Whether the model detects that it is lost and searches the map for its place again
        (``RelocalisationParams``). Starts as ``params.relocalisation.enabled``."""
        return self._relocalise

    @relocalisation.setter
    def relocalisation(self, enabled: bool) -> None:
        self._relocalise = _as_switch("relocalisation", enabled)
        self._last_view, self._continuity = None, (1.0, None)  # the views go unwatched when off

    @property
    def relaxation(self) -> bool:
        """Whether the map corrects itself (``MapRelaxationParams``): relaxed place cell poses,
        links with rotations, the gate on loop closures. Starts as
        ``params.relaxation.enabled``; off, the graph's poses are forgotten."""
        return self._relax

    @relaxation.setter
    def relaxation(self, enabled: bool) -> None:
        self._relax = _as_switch("relaxation", enabled)
        if not self._relax:
            self._map = None
            self.graph.clear_poses()

    @property
    def map_relaxation(self) -> MapRelaxation | None:
        """The pose graph kept with the navigation graph while ``relaxation`` is on (made from
        the graph on first use, so a loaded map or a switch turned on mid-run works), else
        None."""
        if not self._relax:
            return None
        if self._map is None or self._map.graph is not self.graph:
            self._map = MapRelaxation.from_graph(
                self.graph,
                self.params.relaxation,
                self.primary.params.spacing,
                self.head_direction.params.n_cells,
            )
        return self._map

    def unlink(self, a: int, b: int) -> None:
        """Remove the link a-b from the map: the navigation graph's edge and the pose graph's,
        so that neither Eq. 3 nor the relaxed poses follow it any more."""
        self.graph.unlink(a, b)
        if self._map is not None:
            self._map.remove_link(a, b)

    @property
    def lost(self) -> bool:
        """Whether the model is lost (since ``Event.LOST``, until ``Event.RELOCALISED``)."""
        return self._lost

    @property
    def switch_filter(self) -> SwitchFilter | None:
        """The restriction of tracking switches in force (``inhibit_switching``), or None."""
        return self._switch_filter

    @contextmanager
    def inhibit_switching(self, allowed: SwitchFilter | None) -> Iterator[None]:
        """While active, tracking (Sec. 4.7) may switch only to the neighbours that
        ``allowed(active place cell)`` returns (None from it, or ``allowed=None``: all of them).
        Sec. 4.8: in repeat mode "the system will only consider the next place cell of the
        sequence, inhibiting other neighbors". Eq. 3 and recognition still see the whole graph."""
        before = self._switch_filter
        self._switch_filter = allowed
        try:
            yield
        finally:
            self._switch_filter = before

    # the step ---------------------------------------------------------------------------------
    def step(
        self,
        context: Context | tuple[np.ndarray, np.ndarray],
        store: Context | Callable[[], Context] | None = None,
        motion: SelfMotion | None = None,
    ) -> Estimate:
        """Process one observed context and return the estimate: predict, measure, filter,
        upkeep (see the module docstring).

        ``store``: what a place cell created at this step stores, if not ``context`` itself: a
        denser rendering of the same view (a Context, or a function giving one, called only when
        a place cell is created). A range sensor's surfaces are best remembered densely and
        evenly sampled, and matched by their beams.

        ``motion``: what odometry or a gyro measured since the last step. It becomes the
        prediction (path integration) and the grid match corrects it, each weighted by the
        other's uncertainty (``FusionParams``); with no view, or none that fits, the model
        dead-reckons on it (``Event.DEAD_RECKONED``). None: the paper's prediction.
        """
        if motion is not None and not isinstance(motion, SelfMotion):
            raise SelfMotionError(
                f"Navigator.step: motion must be a SelfMotion or None, got {type(motion).__name__}"
            )
        ctx = self._limited(_as_context(context))
        self._t += 1
        self._fused = motion is not None
        if motion is None and self._active is not None:
            self._ekf.forget()  # the paper's step keeps no uncertainty: unknown from here
        self._context = ctx
        stored_ctx: Context | Callable[[], Context] = (
            ctx if store is None else self._limited(store) if isinstance(store, Context) else store
        )
        ctx = _within(ctx, self.params.max_match_distance)
        previous = self._active
        if self._active is None:
            return self._first_place_cell(ctx, stored_ctx)
        if motion is None:
            pred_pos, pred_head = self._predict()
        else:
            pred_pos, pred_head = self._predict_motion(motion)
        self._predicted = (pred_pos, pred_head)
        match = self._measure(ctx, pred_pos, pred_head)
        refused = False
        if match is not None and motion is not None:
            view_cov = self._ekf.match_covariance(match.quality)
            # a gyro alone leaves the translation to the model's own movement, whose error
            # grows faster than its deviation says: only a measured translation gates the view
            innovation = self._innovation(match, pred_pos, pred_head)
            if motion.translation_measured and not self._ekf.gate(innovation, view_cov):
                match, refused = None, True
        if match is None:
            # keep the prediction and say so; it goes on unmeasured, so the next match searches
            # the wide window
            self._wide_next = True
            if motion is not None:
                self._dead_reckon(pred_pos, pred_head)
            else:
                self._pos, self._heading = pred_pos, float(wrap_angle(pred_head))
            self._match = None
            # cues seen, none fits: a surprise (a view the gate refused is not: the model
            # trusts its self-motion until the view fits again)
            if self._relocalising() and not ctx.is_empty and not refused:
                found = self._lost_and_found(ctx, 0.0, stored_ctx, previous)
                if found is not None and found.events:
                    return found
            event = Event.NO_ESTIMATE if motion is None else Event.DEAD_RECKONED
            return self._estimate((event,), 0.0, None, previous)
        if motion is None:
            self._filter(match, pred_pos, pred_head)
        else:
            self._fuse(match, pred_pos, pred_head, view_cov, innovation)
        self._secondary_modules(ctx)
        if self._refining is not None:
            self._refine_frame(ctx, match)
        relocalising = self._relocalising()
        if relocalising:
            found = self._lost_and_found(ctx, match.quality, stored_ctx, previous)
            if found is not None:
                return found
        events, linked = self._upkeep(ctx, match.quality, stored_ctx, previous)
        if self._lost:
            self._fragment.update(e for e in (linked,) if e is not None)
        if relocalising:
            self._remember_view(ctx)
        else:  # a step given a self-motion: the views go unwatched
            self._last_view = None
        return self._estimate(tuple(events), match.quality, linked, previous)

    # lost and found ------------------------------------------------------------------------------
    def _relocalising(self) -> bool:
        """Whether this step watches for being lost and searches the map: ``relocalisation`` on,
        and the step given no self-motion unless ``RelocalisationParams.with_self_motion``."""
        return self._relocalise and (
            not self._fused or self.params.relocalisation.with_self_motion
        )

    def _lost_and_found(
        self,
        ctx: Context,
        quality: float,
        stored_ctx: Context | Callable[[], Context],
        previous: int | None,
    ) -> Estimate | None:
        """The lost state's part of a step (see ``RelocalisationParams``): an Estimate when it
        decides the step (held upkeep, lost, relocalised), None when the step goes on as usual."""
        rp = self.params.relocalisation
        recent = self._recent_quality
        surprising = (
            recent is not None
            and quality < rp.surprise_quality
            and quality < rp.surprise_ratio * recent
        )
        # a milder drop held for longer: a kidnap to a view that half fits the belief
        doubtful = (
            recent is not None
            and quality < rp.surprise_quality
            and quality < rp.doubt_ratio * recent
        )
        self._doubts = self._doubts + 1 if doubtful else 0
        if rp.continuity_quality is not None:
            # from a view below continuity_ratio of the recent mean until one fits again, each
            # view is matched in the one before
            watched = recent is not None and quality < rp.continuity_ratio * recent
            if not (surprising or doubtful or watched):
                self._continuity = (1.0, None)
            elif not self._lost:
                q, pose = self._view_continuity(ctx)
                self._continuity = (min(self._continuity[0], q), pose)
        if self._doubts >= rp.doubt_steps and not self._lost:
            surprising = True
            self._surprises = max(self._surprises, rp.lost_steps - 1)
        if not surprising:
            self._surprises = 0
            self._recent_quality = (
                quality if recent is None else recent + (quality - recent) / rp.memory_steps
            )
        if self._lost:
            self._lost_travel += float(np.hypot(*self._vel))
        if self._lost and (rp.max_lost_travel is None or self._lost_travel <= rp.max_lost_travel):
            found = self._search_map(ctx)
            if found is not None:
                cid, m = found
                self._abandoned |= self._fragment
                self._take_place(cid, m.position, m.heading, np.zeros(2), 0.0)
                self._match = m
                self._recent_quality = m.quality
                return self._estimate((Event.RELOCALISED,), m.quality, cid, previous)
        if not surprising:
            return None
        self._surprises += 1
        if self._surprises < rp.lost_steps:
            # doubt: hold the upkeep, so that a view that does not fit writes nothing
            self._remember_view(ctx)
            return self._estimate((), quality, None, previous)
        limit = rp.continuity_quality
        q, pose = self._continuity
        if not self._lost and limit is not None and pose is not None and q >= limit:
            # each view has gone on fitting the one before: the agent has not been moved, its
            # view has left the active place cell's context. A new place cell where the last
            # view and this one put the agent (fused with a self-motion: where the filter does)
            if not self._fused:
                self._pos = self._last_view.position + pose[:2]
                self._heading = float(wrap_angle(pose[2]))
            self._surprises = self._doubts = 0
            self._continuity = (1.0, None)
            self._renew_now = True
            return None
        # lost (or, lost already, the fragment's own tracking has failed): a place cell of its
        # own carries the tracking while the map is searched
        events = (Event.CREATED,) if self._lost else (Event.LOST, Event.CREATED)
        if not self._lost:
            self._lost_travel = 0.0
        self._lost = True
        self._pending = None  # a closure waiting from where the model was is no longer followed
        self._surprises = 0
        self._doubts = 0
        self._hypotheses = []
        self._abandoned |= self._fragment
        cell = self._create(
            self._stored(stored_ctx), self._heading, np.zeros(2), ((0, 0),) * len(self.modules)
        )
        self._fragment = {cell.id}
        self._activate(cell.id)
        self._pos = np.zeros(2)
        self._ekf.frame_defined()
        self._vel = np.zeros(2)
        self._omega = 0.0
        self._match = None
        self._recent_quality = None
        return self._estimate(events, quality, cell.id, previous)

    def _remember_view(self, ctx: Context) -> None:
        """Keep this step's view and pose for the next step's ``_view_continuity`` (none while
        lost: the fragment's views are not the map's)."""
        self._last_view = (
            None if self._lost or self._active is None
            else _LastView(ctx, self._heading, self._pos.copy(), self._active)
        )  # fmt: skip

    def _view_continuity(self, ctx: Context) -> tuple[float, np.ndarray | None]:
        """The view matched in the last step's view (Eq. 2), around the movement predicted
        since: its quality (0 without a last view) and its pose (x, y, heading; None without a
        match), in the active place cell's frame less the last view's position. A view
        leaving the active place cell's context fades gradually and each view still fits the
        one before; a kidnap breaks with it (``RelocalisationParams.continuity_quality``). The
        prediction, not the estimate: a match in the active place cell that has gone wrong
        puts the estimate anywhere."""
        last = self._last_view
        if last is None or last.cell != self._active or len(last.context) == 0 or ctx.is_empty:
            return 0.0, None
        stored = last.context.transformed(last.heading, np.zeros(2))
        # a negative id is never the graph's; the scorer is dropped once the view is matched
        view = PlaceCell(-1, stored.types, stored.xy, self.params.place_cell, heading=last.heading)
        pred_pos, pred_head = self._predicted
        try:
            m = self._track(self.primary, ctx, pred_head, pred_pos - last.position, view)
        finally:
            self.primary.forget(view.id)
        if m is None:
            return 0.0, None
        return float(m.quality), np.array([*m.position, m.heading])

    def _take_place(
        self, cell_id: int, position: np.ndarray, heading: float, velocity: np.ndarray,
        omega: float,
    ) -> None:  # fmt: skip
        """Make ``cell_id`` active with the agent at this pose, out of any lost state: the
        search, the waiting closure and the surprise counters (about the frame left) start
        afresh."""
        self._activate(cell_id)
        self._lost = False
        self._last_view = None
        self._fragment = set()
        self._hypotheses = []
        self._pending = None
        self._surprises = self._doubts = 0
        self._pos = np.array(position, dtype=float)
        self._heading = float(wrap_angle(heading))
        self._vel = np.array(velocity, dtype=float)
        self._omega = float(omega)
        if self._fused:
            self._ekf.reset(self._last_quality())
        else:
            self._ekf.forget()

    def _search_map(self, ctx: Context) -> tuple[int, ModuleMatch] | None:
        """While lost: the places outside the lost fragment that the view matches, each followed
        as the agent moves; the one place returned once it has held over enough travel and no
        other place still fits (None until then).

        A candidate from the recognition cascade is a hypothesis: the pose the match gives in
        that place cell, and the rotation between the fragment's frame and the map's. At each
        later step the fragment's own tracking says how the agent moved; the hypothesis
        predicts where that puts it in the map, and the grid match there must confirm it
        (quality ``confirm_quality``, within ``confirm_radius``). An alias that looks like the
        place from one spot drifts off it as the agent moves, and is dropped; an alias that
        keeps fitting (a symmetric world) keeps the model lost, since no place is then
        distinct from every other live hypothesis."""
        rp = self.params.relocalisation
        if ctx.is_empty:
            self._hypotheses = []
            return None
        live: list[_Hypothesis] = []
        for hyp in self._hypotheses:
            followed = self._follow_hypothesis(ctx, hyp)
            if followed is not None and not any(self._same_place(followed, h) for h in live):
                live.append(followed)
        for hyp in self._new_hypotheses(ctx):
            if not any(self._same_place(hyp, h) for h in live):
                live.append(hyp)
        live.sort(key=lambda h: (-h.travel, -h.match.quality, h.cell))
        live = live[: rp.max_hypotheses]
        self._hypotheses = live
        if not live:
            return None
        best = live[0]
        if best.count < rp.confirm_steps or best.travel < rp.confirm_travel or best.misses:
            return None  # not enough evidence yet, or the latest step did not confirm it
        # the ambiguity test: every other live hypothesis that still fits nearly as well must
        # be the same place seen through another place cell
        for other in live[1:]:
            if other.match.quality >= rp.ambiguity_ratio * best.match.quality:
                return None
        if not self._fragment_fits(best):
            self._hypotheses.remove(best)  # contradicted by the way here: an alias
            return None
        # and a wider look for a twin the per-step candidates did not reach (at most once per
        # confirm_steps steps: a twin it finds is followed as a rival from then on)
        if self._t - self._twin_look < rp.confirm_steps:
            return None
        self._twin_look = self._t
        for twin in self._new_hypotheses(ctx, rp.candidates * rp.twin_factor):
            if self._same_place(best, twin):
                continue
            if twin.match.quality >= rp.ambiguity_ratio * best.match.quality:
                self._hypotheses.append(twin)
                return None
        return best.cell, best.match

    def _fragment_fits(self, best: _Hypothesis) -> bool:
        """Whether the lost fragment's past agrees with the place found: each of its other place
        cells, taken into the map by the hypothesis, must match the map's place cell there
        wherever their contexts overlap. A twin shows the same view, not the same way to it."""
        rp = self.params.relocalisation
        module = self.primary
        rot = best.match.heading - self._heading  # the fragment's frame to the map's
        rotation = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
        reach = self.graph.reach_from(best.cell)
        ids = [i for i in reach if i not in self._fragment and i not in self._abandoned]
        origins = np.array([reach[i].position for i in ids]).reshape(-1, 2)  # (M, 2)
        idx, hs = self.head_direction.window(rot, self.params.head_direction.tracking_window_deg)
        for f, r in self.graph.reach_from(self._active).items():
            if f == self._active or f not in self._fragment or not origins.size:
                continue
            at = best.match.position + rotation @ (r.position - self._pos)  # in best.cell's frame
            k = int(np.argmin(np.hypot(*(origins - at).T)))
            expected = at - origins[k]
            if float(np.max(np.abs(expected))) > module.params.extent:
                continue  # the map has no place there: no evidence either way
            seen, there = self.graph[f], self.graph[ids[k]]
            if not len(seen):
                continue
            m = module.localise(seen.types, seen.xy, hs, idx, expected,
                                module.params.tracking_radius, place_cell=there)  # fmt: skip
            if m is None:
                continue
            overlap, quality = self._overlap_quality(Context(seen.types, seen.xy), there, m)
            if overlap < self.params.graph.min_overlap:
                continue
            if (
                quality < rp.confirm_quality
                or float(np.hypot(*(m.position - expected))) > rp.same_place_radius
            ):
                return False
        return True

    def _same_place(self, a: _Hypothesis, b: _Hypothesis) -> bool:
        """Whether two hypotheses put the agent at the same place of the map: b's pose, taken
        through the graph into a's place cell, lies within ``same_place_radius`` of a's."""
        rp = self.params.relocalisation
        if abs(float(wrap_angle(a.match.heading - b.match.heading))) > math.radians(
            rp.confirm_heading_deg
        ):
            return False
        if a.cell == b.cell:
            offset = np.zeros(2)
        else:
            rel = self.graph.relative_position(a.cell, b.cell)
            if rel is None:
                return False
            offset = rel
        d = (b.match.position + offset) - a.match.position
        return float(np.hypot(*d)) <= rp.same_place_radius

    def _new_hypotheses(self, ctx: Context, k: int | None = None) -> list[_Hypothesis]:
        """The candidates of the recognition cascade (its ``k`` best, default ``candidates``)
        confirmed by the grid match."""
        rp = self.params.relocalisation
        hdp = self.params.head_direction
        excluded = self._fragment | self._abandoned
        k = rp.candidates if k is None else k
        out: list[_Hypothesis] = []
        for cid, _score, heading in self._place_index().query(ctx, k=k + len(excluded)):
            if cid in excluded:
                continue
            k -= 1
            if k < 0:
                break  # the k best outside the lost fragments have been tried
            pc = self.graph[cid]
            idx, hs = self.head_direction.window(heading, hdp.recognition_window_deg)
            m = self.primary.localise(
                ctx.types, ctx.xy, hs, idx, np.zeros(2), radius=None, place_cell=pc
            )
            if m is None or m.quality < rp.confirm_quality:
                continue
            overlap, _ = self._overlap_quality(ctx, pc, m)
            if overlap < self.params.graph.min_overlap:
                continue
            if not _distinct(self.primary, ctx, m, pc, rp.distinct_shifts, rp.distinct_ratio):
                continue
            out.append(_Hypothesis(cid, m, self._active, self._pos.copy(), self._heading, 1))
        return out

    def _follow_hypothesis(self, ctx: Context, hyp: _Hypothesis) -> _Hypothesis | None:
        """The hypothesis one step on: the fragment's movement, turned into the candidate's
        frame, predicts the pose there; the grid match must find it (None: dropped). Near a
        neighbour of its place cell, the hypothesis moves to that neighbour, as tracking does
        (Sec. 4.7), so that it can be followed farther than one place cell's context reaches."""
        rp = self.params.relocalisation
        m0 = hyp.match
        if hyp.fragment_cell != self._active:
            if not self.graph.has_edge(hyp.fragment_cell, self._active):
                # the fragment started again, unlinked: followed on from here
                return replace(hyp, fragment_cell=self._active,
                               fragment_position=self._pos.copy(),
                               fragment_heading=self._heading)  # fmt: skip
            # the fragment's tracking moved on to a place cell linked to the last one: where the
            # hypothesis was last fitted, taken through the link into the new frame, so that
            # the movement since is not lost
            link = self.graph.edge_pose(hyp.fragment_cell, self._active)
            c, s = math.cos(-link[2]), math.sin(-link[2])
            d = hyp.fragment_position - link[:2]
            hyp = replace(
                hyp,
                fragment_cell=self._active,
                fragment_position=np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]]),
                fragment_heading=float(wrap_angle(hyp.fragment_heading - link[2])),
            )
        rot = m0.heading - hyp.fragment_heading  # the fragment's frame to the candidate's
        c, s = math.cos(rot), math.sin(rot)
        d = self._pos - hyp.fragment_position
        predicted = m0.position + np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        heading = m0.heading + float(wrap_angle(self._heading - hyp.fragment_heading))
        cell = hyp.cell
        # the neighbour nearest the predicted position, if nearer than the place cell itself
        nearest = float(np.hypot(*predicted))
        for nb, offset in sorted(self.graph.neighbours(cell).items()):
            if nb in self._abandoned or nb in self._fragment:
                continue
            dist = float(np.hypot(*(predicted - offset)))
            if dist < nearest - self.params.graph.switch_hysteresis:
                nearest, cell, shift = dist, nb, offset
        if cell != hyp.cell:
            predicted = predicted - shift
        m = self._track(self.primary, ctx, heading, predicted, self.graph[cell])
        if m is None:
            return None
        where = (
            float(np.hypot(*(m.position - predicted))) <= rp.confirm_radius
            and abs(float(wrap_angle(m.heading - heading))) <= np.deg2rad(rp.confirm_heading_deg)
        )
        confirmed = where and m.quality >= rp.confirm_quality
        # a view that fits where the place puts it, only less well: no evidence either way
        held = where and m.quality >= rp.hold_ratio * rp.confirm_quality
        misses = 0 if confirmed else hyp.misses if held else hyp.misses + 1
        if misses > rp.confirm_misses:
            return None
        if not where:
            # off where the fragment's movement puts it: followed on from the last pose that
            # fitted, so that a jump is never absorbed (an alias drifting off stays off)
            return replace(hyp, misses=misses)
        moved = float(np.hypot(*d)) + rp.turn_distance * abs(
            float(wrap_angle(self._heading - hyp.fragment_heading))
        )
        # a poor view where the place should be: followed from it, but no confirmation and no
        # travel (evidence comes from confirmed steps only)
        return _Hypothesis(cell, m, self._active, self._pos.copy(), self._heading,
                           hyp.count + int(confirmed), hyp.travel + (moved if confirmed else 0.0),
                           misses)  # fmt: skip

    def _place_index(self) -> PlaceRecognizer:
        """The recognition cascade over every place cell's current context (kept in step with
        the graph: a place cell whose context changed is stored again)."""
        if self._recognizer is None:
            pcp = self.params.place_cell
            self._recognizer = PlaceRecognizer(
                RecognitionParams(alpha=pcp.alpha, normalisation=pcp.normalisation)
            )
        rec = self._recognizer
        for cid in self.graph.ids:
            pc = self.graph[cid]
            if self._indexed.get(cid) != pc.version and len(pc):
                rec.add(cid, Context(pc.types, pc.xy))
                self._indexed[cid] = pc.version
        return rec

    # the stages of a step ----------------------------------------------------------------------
    def _first_place_cell(
        self, ctx: Context, stored_ctx: Context | Callable[[], Context]
    ) -> Estimate:
        """The first view with cues creates the first place cell, where the agent stands."""
        if ctx.is_empty:
            return self._estimate((Event.NO_ESTIMATE,), 0.0, None, None)
        pc = self._create(
            self._stored(stored_ctx), self._heading, np.zeros(2), ((0, 0),) * len(self.modules)
        )
        self._activate(pc.id)
        self._ekf.reset(self._last_quality())
        self._ekf.frame_defined()  # the first place cell's frame is defined by this pose
        return self._estimate((Event.CREATED,), 1.0, pc.id, None)

    def _predict_motion(self, motion: SelfMotion) -> tuple[np.ndarray, float]:
        """Predict from a self-motion (path integration, ``SelfMotionFilter.predict``): the
        measured movement applied to the last estimate; a gyro alone turns the model's last
        movement."""
        v = self._vel if self.params.extrapolate else np.zeros(2)
        return self._ekf.predict(self._pos, self._heading, v, motion, self._last_quality())

    def _last_quality(self) -> float:
        """The last match's quality (1 without one): the pose's uncertainty when none is kept."""
        return self._match.quality if self._match is not None else 1.0

    def _into_frame(self, link: np.ndarray) -> None:
        """Move the pose, the movement repeated and the covariance into the frame of a place
        cell whose pose (x, y, rotation) in the current frame is ``link``."""
        rot = float(link[2])
        c, s = math.cos(-rot), math.sin(-rot)
        r = np.array([[c, -s], [s, c]])
        self._pos = r @ (self._pos - link[:2])
        self._heading = float(wrap_angle(self._heading - rot))
        self._vel = r @ self._vel
        self._ekf.rotate(r)

    def _innovation(self, match: ModuleMatch, pred_pos: np.ndarray, pred_head: float) -> np.ndarray:
        r = match.position - pred_pos
        return np.array([r[0], r[1], float(wrap_angle(match.heading - pred_head))])

    def _dead_reckon(self, pred_pos: np.ndarray, pred_head: float) -> None:
        """No view fused: the pose is the prediction from the self-motion, and the movement the
        model would repeat is that movement."""
        self._remember_movement(pred_pos - self._pos, float(wrap_angle(pred_head - self._heading)))
        self._pos, self._heading = pred_pos, float(wrap_angle(pred_head))

    def _fuse(
        self, match: ModuleMatch, pred_pos: np.ndarray, pred_head: float, r_cov: np.ndarray,
        innovation: np.ndarray,
    ) -> None:  # fmt: skip
        """The EKF update (``SelfMotionFilter.update``): the match corrects the predicted pose,
        and the movement repeated is the corrected one."""
        self._match = match
        self.head_direction.record(match.heading_indices, match.heading_activity)
        update = self._ekf.update(innovation, r_cov)
        new_pos = pred_pos + update[:2]
        new_head = pred_head + update[2]
        self._remember_movement(new_pos - self._pos, float(wrap_angle(new_head - self._heading)))
        self._pos = new_pos
        self._heading = float(wrap_angle(new_head))

    @property
    def sensor_calibration(self) -> tuple[float, float]:
        """The fused sensor's estimated gyro bias (rad per step) and odometer scale error."""
        return float(self._ekf.sensor[0]), float(self._ekf.sensor[1])

    @property
    def measured_noise(self) -> tuple[np.ndarray, np.ndarray]:
        """The view's and the self-motion's variances as measured from the data over their
        declared ones (``FusionParams.noise_evidence``), each (3,) for (x, y, heading): 1 where
        nothing says otherwise."""
        return self._ekf.noise_scales()

    @property
    def filter_state(self) -> FilterState:
        """The self-motion filter's state now (a copy), for saving with a map."""
        return self._ekf.state

    def set_filter_state(self, state: FilterState) -> None:
        """Restore a saved :attr:`filter_state` (after ``set_pose``, which resets it): the
        pose's covariance and the sensor's calibration, so that fusion goes on where it was."""
        self._ekf.set_state(state)

    @property
    def lost_state(self) -> LostState:
        """The lost-and-found search's state now, for saving with a map."""
        return LostState(
            lost=self._lost,
            travel=float(self._lost_travel),
            fragment=frozenset(self._fragment),
            abandoned=frozenset(self._abandoned),
            recent_quality=self._recent_quality,
            surprises=self._surprises,
            doubts=self._doubts,
        )

    def set_lost_state(self, state: LostState) -> None:
        """Restore a saved :attr:`lost_state` (after ``set_pose``, which ends any lost state).
        Every place cell it names must be in the graph; the active one must be in the fragment
        when lost, and not abandoned. With ``relocalisation`` off the model searches nothing:
        restored lost, it stays lost (as when the switch is turned off while lost)."""
        if not isinstance(state, LostState):
            raise ContextError(f"set_lost_state needs a LostState, got {state!r}")
        missing = sorted(i for i in state.fragment | state.abandoned if i not in self.graph)
        if missing:
            raise ContextError(f"set_lost_state names place cell {missing[0]}, which the map lacks")
        if self._active in state.abandoned:
            raise ContextError(f"set_lost_state: the active place cell {self._active} is abandoned")
        if state.lost and self._active not in state.fragment:
            raise ContextError(
                f"set_lost_state: lost, but the active place cell {self._active} is not in the "
                "lost fragment"
            )
        self._lost = state.lost
        self._lost_travel = float(state.travel)
        self._fragment = set(state.fragment)
        self._abandoned = set(state.abandoned)
        self._recent_quality = None if state.recent_quality is None else float(state.recent_quality)
        self._surprises = int(state.surprises)
        self._doubts = int(state.doubts)
        self._hypotheses = []
        self._pending = None
        self._around = None  # the all-round update's candidates leave abandoned place cells out

    @property
    def view_watch(self) -> ViewWatch | None:
        """The continuity watch now (``RelocalisationParams.continuity_quality``), for saving
        with a map; None when there is no last view to match the next one in."""
        last = self._last_view
        if last is None:
            return None
        lowest, pose = self._continuity
        return ViewWatch(
            last.context.types, last.context.xy, last.heading, tuple(last.position), last.cell,
            lowest, None if pose is None else tuple(float(v) for v in pose),
        )  # fmt: skip

    def set_view_watch(self, watch: ViewWatch | None) -> None:
        """Restore a saved :attr:`view_watch` (after ``set_pose``); its place cell must be in
        the graph."""
        if watch is None:
            self._last_view, self._continuity = None, (1.0, None)
            return
        if not isinstance(watch, ViewWatch):
            raise ContextError(f"set_view_watch needs a ViewWatch or None, got {watch!r}")
        if watch.cell not in self.graph:
            raise ContextError(f"set_view_watch names place cell {watch.cell}, which the map lacks")
        self._last_view = _LastView(
            Context(watch.types, watch.xy), watch.heading, np.array(watch.position), watch.cell
        )
        self._continuity = (watch.lowest, None if watch.pose is None else np.array(watch.pose))

    def _predict(self) -> tuple[np.ndarray, float]:
        """Predict: the pose after repeating the last estimated movement (Sec. 3.3), or the last
        forward speed along the heading (``motion_model="forward"``); no movement without
        ``extrapolate``."""
        pred_head = self._heading + (self._omega if self.params.extrapolate else 0.0)
        if not self.params.extrapolate:
            pred_pos = self._pos.copy()
        elif self.params.motion_model == "forward":
            forward = float(np.hypot(*self._vel))
            pred_pos = self._pos + forward * np.array([np.cos(pred_head), np.sin(pred_head)])
        else:
            pred_pos = self._pos + self._vel
        return pred_pos, pred_head

    def _measure(self, ctx: Context, pred_pos: np.ndarray, pred_head: float) -> ModuleMatch | None:
        """Measure: Eq. 2 around the prediction in the active place cell, over the tracking
        windows of head direction and grid cells; when the quality drops by more than
        ``wide_search_ratio``, again over every head direction cell. The grid window is
        ``steady_radius`` when the step before was measured in the same frame, else
        ``tracking_radius``: the first step in a frame carries the link's error, and a step
        after an unmeasured one (no view, none that fitted, one the gate refused) the error of
        the prediction carried on."""
        if ctx.is_empty:
            return None
        hd = self.head_direction
        gp = self.primary.params
        radius = gp.tracking_radius
        if gp.steady_radius is not None and not self._wide_next:
            radius = gp.steady_radius
        self._wide_next = False
        sparse = len(ctx) < hd.params.min_heading_cues
        match = self._track(
            self.primary, ctx, pred_head, pred_pos, radius=radius,
            window_deg=0.0 if sparse else None,
        )  # fmt: skip
        # a gyro knows the turn; a sparse view cannot tell it
        ratio = 0.0 if self._fused or sparse else hd.params.wide_search_ratio
        # no match yet (the place cell was just made from the last view) or none last step
        # (lost): compare with a perfect match
        last = self._match.quality if self._match is not None else 1.0
        if ratio > 0.0 and (match is None or match.quality < ratio * last):
            wide = self.primary.localise(
                ctx.types, ctx.xy, hd.angles, np.arange(hd.params.n_cells), pred_pos, radius
            )
            if wide is not None and (match is None or wide.score > match.score):
                match = wide
        return match

    def _filter(self, match: ModuleMatch, pred_pos: np.ndarray, pred_head: float) -> None:
        """Filter: an alpha-beta filter of the measured pose around the prediction (alpha = 1:
        the measurement as it is, Eq. 2; below 1, successive noisy views are averaged), and the
        movement the next prediction repeats, clamped to a plausible speed and turn."""
        self._match = match
        self.head_direction.record(match.heading_indices, match.heading_activity)
        a, b = self.params.smoothing
        r_pos = match.position - pred_pos
        r_head = float(wrap_angle(match.heading - pred_head))
        new_pos = pred_pos + a * r_pos
        new_head = pred_head + a * r_head
        if self.params.motion_model == "forward":
            # the movement's component along the heading, never backwards (see NavigatorParams)
            ahead = np.array([np.cos(new_head), np.sin(new_head)])
            moved = float(np.dot(new_pos - self._pos, ahead))
            last = float(np.hypot(*self._vel))
            forward = max(0.0, moved if b >= 1.0 else last + b * (moved - last))
            vel = forward * ahead
        else:
            vel = (new_pos - self._pos) if b >= 1.0 else self._vel + b * r_pos
        omega = (
            float(wrap_angle(new_head - self._heading)) if b >= 1.0 else self._omega + b * r_head
        )
        self._remember_movement(vel, omega)
        self._pos = new_pos
        self._heading = float(wrap_angle(new_head))

    def _remember_movement(self, vel: np.ndarray, omega: float) -> None:
        """The movement the next prediction repeats, clamped to a plausible speed and turn (a
        jump is not a movement to repeat)."""
        speed = float(np.hypot(*vel))
        spacing = self.primary.params.spacing
        max_speed = spacing if self.params.max_speed is None else self.params.max_speed
        if speed > max_speed:
            vel *= max_speed / speed
        max_turn = np.deg2rad(self.head_direction.params.tracking_window_deg) / 2
        self._vel = vel
        self._omega = float(min(max(float(omega), -max_turn), max_turn))  # np.clip, per scalar

    def _upkeep(
        self,
        ctx: Context,
        quality: float,
        stored_ctx: Context | Callable[[], Context],
        previous: int | None,
    ) -> tuple[list[Event], int | None]:
        """Upkeep of the map: the context update (Sec. 4.4), a switch to a closer neighbour
        (Sec. 4.7), and at a border cell a recognition or a new place cell (Sec. 4.5-4.6)."""
        self._update_context(ctx, quality)
        if self._pending is not None:
            closed = self._follow_closure(ctx, quality)
            if closed is not None:
                self._anchor_pending()
                return [Event.RECOGNISED], closed
        events = self._track_neighbours(ctx, quality)
        linked: int | None = None
        renew_below = self.params.renew_quality
        if self._lost:  # the fragment's frame is throwaway: kept tracking by fresh views
            renew_below = max(renew_below, self.params.relocalisation.renew_quality)
        renew_now, self._renew_now = self._renew_now, False
        renew = (
            (quality < renew_below or renew_now or self._turned())
            and Event.SWITCHED not in events
            and previous == self._active
        )
        if self.primary.is_border(self._pos):
            rec = self._recognise(ctx, quality) if self._recognition else None
            if rec is not None:
                events.append(Event.RECOGNISED)
                linked = rec
            else:
                linked = self._create_at_border(self._stored(stored_ctx))
                events.append(Event.CREATED)
        elif renew:
            # the view has left the active place cell's context: a new one where the agent is
            linked = self._create_at_border(self._stored(stored_ctx))
            events.append(Event.CREATED)
        self._anchor_pending()
        return events, linked

    # parts of the stages -------------------------------------------------------------------------
    def _limited(self, ctx: Context) -> Context:
        """The context without the cues beyond ``max_cue_distance``."""
        return _within(ctx, self.params.max_cue_distance)

    def _activity_angles(self) -> np.ndarray:
        """The head directions Eq. 1 is maximised over (``GraphParams.activity_window_deg``)."""
        window = self.params.graph.activity_window_deg
        if window is None:
            return self.head_direction.angles
        return self.head_direction.window(self._heading, window)[1]

    def _stored(self, store: Context | Callable[[], Context]) -> Context:
        """The context a new place cell stores (a ``store`` function is called now)."""
        return store if isinstance(store, Context) else self._limited(_as_context(store()))

    def _estimate(
        self,
        events: tuple[Event, ...],
        quality: float,
        linked: int | None,
        previous: int | None,
    ) -> Estimate:
        return Estimate(
            step=self._t,
            position=self._pos.copy(),
            heading=float(wrap_angle(self._heading)),
            place_cell=self._active,
            events=events,
            quality=float(quality),
            linked=linked,
            previous_place_cell=previous,
            lost=self._lost,
            covariance=(
                None if not self._fused or self._ekf.cov is None else self._ekf.cov[:3, :3].copy()
            ),
        )

    def _turned(self) -> bool:
        """Whether the heading has turned by more than ``renew_turn_deg`` from the one the
        active place cell recorded its context at (not known: the heading at its first upkeep
        since it became active)."""
        limit = self.params.renew_turn_deg
        if limit is None:
            return False
        recorded = self.graph[self._active].heading
        if recorded is not None:
            origin = recorded
        elif self._turn_from is None or self._turn_from[0] != self._active:
            self._turn_from = (self._active, self._heading)
            return False
        else:
            origin = self._turn_from[1]
        return abs(float(wrap_angle(self._heading - origin))) > math.radians(limit)

    def _activate(self, cell_id: int) -> None:
        self._turn_from = None
        self._wide_next = True
        self._active = cell_id
        pc = self.graph[cell_id]
        for module in self.modules:
            module.load(pc)

    def _create(
        self,
        ctx: Context,
        heading: float,
        agent_in_new_frame: np.ndarray,
        grid_cells: tuple[tuple[int, int], ...],
    ) -> PlaceCell:
        """A place cell storing the observed context in its own allocentric-aligned frame."""
        stored = ctx.transformed(heading, agent_in_new_frame) if len(ctx) else ctx
        return self.graph.add_place_cell(stored.types, stored.xy, grid_cells, heading=heading)

    def _create_at_border(self, ctx: Context) -> int:
        """Sec. 4.5: a new place cell at the border cell reached, which becomes the centre (or,
        renewing, at the lattice cell the agent is in)."""
        cell = self.primary.nearest_cell(self._pos)
        centre = self.primary.cells_to_offsets(cell[None])[0]
        residual = self._pos - centre
        grid_cells = tuple(m.cell_of(centre) for m in self.modules)
        mp = self.map_relaxation  # made (from the graph as it is) before the graph changes
        pc = self._create(ctx, self._heading, residual, grid_cells)
        quality = 1.0 if self._match is None else self._match.quality
        info = self._with_pose_covariance(self._link_information(quality))
        self.graph.link(self._active, pc.id, centre, information=info)
        if mp is not None:
            mp.add_created(self._active, pc.id)
        parent = self._active
        self._pos = residual
        self._activate(pc.id)
        self._ekf.frame_defined()
        steps = self.params.graph.refine_steps
        self._refining = (
            _FrameRefinement(parent, pc.id, centre.copy(), steps)
            if steps > 0 and not self._fused and parent is not None
            else None
        )
        return pc.id

    def _refine_frame(self, ctx: Context, match: ModuleMatch) -> None:
        """One view of a new place cell and its parent (``GraphParams.refine_steps``): the view
        matched in the parent, around where the link puts the agent, is one measurement of the
        new frame in the parent's; after the last one the median correction re-anchors the new
        place cell (its context, recorded heading and the agent's pose in it).

        The views are matched in the parent only once the last one is taken, against the
        parent's context as it was at each view: most refinements of a laser in a building are
        cut short by the next place cell, and then nothing is spent on them."""
        r = self._refining
        if (
            self._fused
            or self._lost
            or self._pending is not None
            or self._active != r.child
            or r.parent not in self.graph
            or len(self.graph.neighbours(r.child)) != 1
        ):
            self._refining = None
            return
        parent = self.graph[r.parent]
        if not r.parents or r.parents[-1][1].version != parent.version:
            r.parents.append((len(r.views), parent.copy()))
        r.views.append((ctx, self._heading, self._pos.copy(), match.quality))
        r.steps_left -= 1
        if r.steps_left > 0:
            return
        self._refining = None
        samples = self._refinement_samples(r)
        if len(samples) < 3:
            return
        rot = float(np.median([dh for _, dh, _ in samples]))
        c, s = math.cos(rot), math.sin(rot)
        turn = np.array([[c, -s], [s, c]])
        offset = np.median(
            np.array([in_parent - (r.link + turn @ pos) for in_parent, _, pos in samples]),
            axis=0,
        )
        self.graph[r.child].reanchor(rot, offset)
        # the old frame's pose in the new one is (offset, rot): the new frame's in the old one
        # is its inverse, through which the estimate moves as into a neighbour's frame
        link = np.array([*(-(turn.T @ offset)), -rot])
        self._into_frame(link)
        last = self._last_view
        if last is not None and last.cell == r.child:  # its pose, too, into the new frame
            last.position = turn @ (last.position - link[:2])
            last.heading = float(wrap_angle(last.heading + rot))
        pred_pos, pred_head = self._predicted  # and this step's prediction
        self._predicted = (turn @ (pred_pos - link[:2]), float(wrap_angle(pred_head + rot)))
        self._activate(r.child)  # the modules reload the moved context

    def _refinement_samples(
        self, r: _FrameRefinement
    ) -> list[tuple[np.ndarray, float, np.ndarray]]:
        """Each view of ``r`` matched in the parent's context of its time: (pose in the
        parent, heading there minus heading in the child, position in the child), for the
        views whose match is at least half as good as the child's."""
        module = self.primary
        samples = []
        state = 0
        for k, (ctx, heading, pos, quality) in enumerate(r.views):
            while state + 1 < len(r.parents) and r.parents[state + 1][0] <= k:
                state += 1
            m = self._track(module, ctx, heading, r.link + pos, r.parents[state][1])
            if m is not None and m.quality >= 0.5 * quality:
                samples.append((m.position, float(wrap_angle(m.heading - heading)), pos))
        return samples

    def _secondary_modules(self, ctx: Context) -> None:
        matches: list[ModuleMatch | None] = []
        for i, module in enumerate(self.modules):
            if i == self._primary:
                matches.append(self._match)
                continue
            matches.append(self._track(module, ctx, self._heading, self._pos))
        self.module_matches = tuple(matches)

    def _track(
        self, module: GridModule, ctx: Context, heading: float, position: np.ndarray,
        place_cell: PlaceCell | None = None, radius: int | None = None,
        window_deg: float | None = None,
    ) -> ModuleMatch | None:  # fmt: skip
        """Eq. 2 in ``module`` over the tracking windows: the head direction cells within
        ``window_deg`` of ``heading`` (default ``tracking_window_deg``) and the grid cells around
        ``position`` (within ``radius``, default the module's ``tracking_radius``), in
        ``place_cell`` (default: the one the module has loaded). The heading prior
        (``GridModuleParams.heading_weight``) is centred on ``heading``, except on a step with
        self-motion: the fusion weighs the prediction against the view, which must then be the
        view's own evidence, not already drawn towards the prediction."""
        hd = self.head_direction
        window = hd.params.tracking_window_deg if window_deg is None else window_deg
        idx, angles = hd.window(heading, window)
        return module.localise(
            ctx.types, ctx.xy, angles, idx, position,
            module.params.tracking_radius if radius is None else radius, place_cell=place_cell,
            predicted_heading=None if self._fused else heading,
        )  # fmt: skip

    def _update_context(self, ctx: Context, quality: float) -> None:
        """End of Sec. 4.4: newly seen cues, moved into the active place cell's frame."""
        pcp = self.params.place_cell
        if not self._context_update or quality < pcp.update_min_quality:
            return
        near = _within(ctx, pcp.max_update_distance)
        if near.is_empty:
            return
        moved = _transformed_xy(near.xy, self._heading, self._pos)
        self.active_place_cell.add_cues(near.types, moved)
        if self._all_round and not self._lost:
            self._update_around(ctx, near)

    def _update_around(self, ctx: Context, near: Context) -> None:
        """All-round contexts (``PlaceCellParams.all_round``): the place cells near the agent
        learn the cues new to them, moved into their frames with the view's own localisation in
        each, when it agrees with the pose their links predict and the view overlaps them."""
        pcp = self.params.place_cell
        module = self.primary
        overlap_r2 = self.params.graph.overlap_radius**2
        max_turn = np.deg2rad(pcp.all_round_heading_deg)
        idx, hs = self.head_direction.window(
            self._heading, self.params.head_direction.tracking_window_deg
        )
        tried = 0
        for cid, expected in self._cells_around(pcp.all_round_radius):
            pc = self.graph[cid]
            if not len(pc):
                continue
            # cheap first: at the predicted pose, would the view add to the context and does it
            # overlap it (most steps pass a place cell facing the way it was recorded)
            seen = _transformed_xy(near.xy, self._heading, expected)
            if not np.any(pc.new_cues(near.types, seen)):
                continue
            if _overlap(_transformed_xy(ctx.xy, self._heading, expected), pc.xy, overlap_r2) < (
                pcp.all_round_min_overlap
            ):
                continue
            tried += 1
            m = module.localise(
                ctx.types, ctx.xy, hs, idx, expected, module.params.tracking_radius, place_cell=pc
            )
            if (
                m is not None
                and float(np.hypot(*(m.position - expected))) <= pcp.all_round_tolerance
                and abs(float(wrap_angle(m.heading - self._heading))) <= max_turn
            ):
                overlap, quality = self._overlap_quality(ctx, pc, m)
                if overlap >= pcp.all_round_min_overlap and quality >= pcp.update_min_quality:
                    pc.add_cues(near.types, _transformed_xy(near.xy, m.heading, m.position))
            if tried >= pcp.all_round_cells:
                break

    def _cells_around(self, radius: float) -> list[tuple[int, np.ndarray]]:
        """The place cells (but the active one) whose centre the graph puts within ``radius`` of
        the agent, nearest first, each with the agent's position in its frame."""
        key = (self.graph.version, self._active)
        if self._around is None or self._around[0] != key:
            reach = self.graph.reach_from(self._active)
            ids = [c for c in reach if c != self._active and c not in self._abandoned]
            positions = np.array([reach[c].position for c in ids], float).reshape(-1, 2)
            self._around = (key, np.array(ids, int), positions)
        _, ids, positions = self._around
        if not ids.size:
            return []
        agent = positions - self._pos[None, :]  # (K, 2) the centres relative to the agent
        dist = np.hypot(agent[:, 0], agent[:, 1])
        near = np.flatnonzero(dist <= radius)
        near = near[np.argsort(dist[near], kind="stable")]
        return [(int(ids[k]), self._pos - positions[k]) for k in near]

    def _track_neighbours(self, ctx: Context, current_quality: float) -> list[Event]:
        """Sec. 4.7: the nearest neighbour nearer than the active place cell becomes active, if
        its context sees what is seen now; one with a negative activity is disconnected."""
        gp = self.params.graph
        events: list[Event] = []
        neighbours = self.graph.neighbours(self._active)
        if self._switch_filter is not None:
            keep = self._switch_filter(self._active)
            if keep is not None:
                neighbours = {k: v for k, v in neighbours.items() if k in keep}
        if not neighbours:
            return events
        here = float(np.hypot(*self._pos))
        order = sorted(neighbours, key=lambda k: float(np.hypot(*(self._pos - neighbours[k]))))
        for nb in order:
            dist = float(np.hypot(*(self._pos - neighbours[nb])))
            if dist >= here - gp.switch_hysteresis:
                break
            match = self._match_in(nb, ctx, self._pos - neighbours[nb])
            if match is None:
                # the neighbour never saw this view (coming back the other way with a 180 degree
                # field of view, before the all-round update taught it this side): no evidence
                # for or against it. Keep the active place cell; a new sequence grows from it
                # (Sec. 5.3: "moving back the reverse way")
                continue
            if gp.disconnect_negative:
                act, _ = self.graph[nb].activity(ctx, self._activity_angles())
                if act < 0.0:
                    self.unlink(self._active, nb)
                    events.append(Event.LINK_REMOVED)
                    continue
            if match[1] < gp.switch_quality_ratio * current_quality:
                continue
            m = match[0]
            left = self._active
            self._activate(nb)
            if self._fused and self._ekf.cov is not None:
                # the fused pose moved into the neighbour's frame through the link (the view
                # was fused already): the frame changes, not the estimate
                self._into_frame(self.graph.edge_pose(left, nb))
            else:
                self._pos = m.position.copy()
                self._heading = float(wrap_angle(m.heading))
            events.append(Event.SWITCHED)
            break
        return events

    def _match_in(
        self, cell_id: int, ctx: Context, expected: np.ndarray
    ) -> tuple[ModuleMatch, float] | None:
        """Track the view in another place cell around an expected position (the tracking
        windows), and the match quality on the cues its context covers."""
        module = self.primary
        pc = self.graph[cell_id]
        idx, hs = self.head_direction.window(
            self._heading, self.params.head_direction.tracking_window_deg
        )
        m = module.localise(
            ctx.types, ctx.xy, hs, idx, expected, module.params.tracking_radius, place_cell=pc
        )
        if m is None:
            return None
        overlap, quality = self._overlap_quality(ctx, pc, m)
        if overlap < self.params.graph.min_overlap:
            return None
        return m, quality

    def _recognise(self, ctx: Context, current_quality: float) -> int | None:
        """Sec. 4.6, gated and confirmed (``docs/interpretation.md``, "Recognition"): the linked id
        or None."""
        gp = self.params.graph
        hdp = self.params.head_direction
        candidates: list[tuple[float, int, np.ndarray, float, float]] = []
        angles = self._activity_angles()
        gate = self._recognition_gate()
        if gate is None:
            return None
        ids, expected_all, bounds, expected_heading, implied_at = gate
        gated = np.max(np.abs(expected_all), axis=1) <= self.primary.params.extent + bounds
        s_obs: dict[float, float] = {}  # the view's own Eq. 4, the same for every candidate
        for k in np.flatnonzero(gated):
            cid, expected, bound = ids[k], expected_all[k], float(bounds[k])
            pc = self.graph[cid]
            alpha = pc.params.alpha
            if alpha not in s_obs:
                s_obs[alpha] = pc.observed_similarity(ctx)
            act, _ = pc.activity(ctx, angles, observed_self_similarity=s_obs[alpha])  # Eq. 1
            if act >= gp.recognition_threshold:
                candidates.append((act, cid, expected, bound, expected_heading[cid]))
        candidates.sort(key=lambda c: (-c[0], c[1]))
        module = self.primary
        # confirm each candidate by the grid match against its context (Sec. 4.4)
        matched: list[tuple[int, ModuleMatch, float, bool, np.ndarray]] = []
        for _act, cid, expected, bound, heading in candidates[: gp.max_candidates]:
            candidate = self.graph[cid]
            idx, hs = self.head_direction.window(heading, hdp.recognition_window_deg)
            m = module.localise(
                ctx.types, ctx.xy, hs, idx, expected, radius=None, place_cell=candidate
            )
            if m is None:
                continue
            overlap, quality = self._overlap_quality(ctx, candidate, m)
            if overlap < gp.min_overlap or quality < gp.confirm_min_quality:
                continue
            if gp.distinct_shifts and not self._distinct(module, ctx, m, candidate):
                continue
            # a maximum on the edge of the heading window is no maximum: the true alignment may
            # lie outside the window, and the best one inside is then an alias
            if abs(m.coarse_heading - hs[0]) < 1e-9 or abs(m.coarse_heading - hs[-1]) < 1e-9:
                continue
            ok = (
                quality >= gp.confirm_ratio * current_quality
                and float(np.hypot(*(m.position - expected))) <= bound
                and not module.is_border(m.position)
                and (
                    gp.recognition_radius is None
                    or float(np.hypot(*m.position)) <= gp.recognition_radius
                )
            )
            # where this match puts the agent, in the active place cell's frame
            implied = implied_at(cid, m)
            matched.append((cid, m, quality, ok, implied))
        # neighbouring place cells that match must agree on where the agent is: an alias one or
        # two blocks away is outvoted by the cells around the true place
        best: tuple[tuple[int, float], int, ModuleMatch] | None = None
        for cid, m, quality, ok, implied in matched:
            if not ok:
                continue
            support = sum(
                1
                for other, _, _, _, p in matched
                if other != cid and float(np.hypot(*(p - implied))) <= gp.support_radius
            )
            if support < gp.min_support:
                continue
            key = (support, quality)
            if best is None or key > best[0]:
                best = (key, cid, m)
        if best is None:
            return None
        _, cid, m = best
        if gp.closure_steps > 0:
            # not yet: the candidate must go on matching as the agent moves (_follow_closure)
            if self._pending is None:
                self._pending = _PendingClosure(
                    cid, m, self._active, self._pos.copy(), self._heading, 0
                )
            return None
        return self._close_loop(cid, m)

    def _close_loop(self, cid: int, m: ModuleMatch) -> int | None:
        """Link the active place cell to ``cid``, where the match ``m`` in it puts the agent, and
        make ``cid`` active; None when the relaxed map's gate rejects the closure."""
        info = self._with_pose_covariance(self._link_information(m.quality))
        mp = self.map_relaxation
        if mp is None:
            offset = self._pos - m.position
            self.graph.link(self._active, cid, offset, information=info, closure=True)
        else:
            # b's frame in a's: the heading re-anchors from a's frame to b's, and the agent's
            # position in both gives b's origin in a's frame
            rot = float(wrap_angle(self._heading - m.heading))
            c, s = math.cos(rot), math.sin(rot)
            p = m.position
            offset = self._pos - np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
            self.graph.link(self._active, cid, offset, rot, information=info, closure=True)
            if not mp.close_loop(self._active, cid):
                return None  # the gate rejected it (and unlinked it): not followed
        self._pos = m.position.copy()
        self._heading = float(wrap_angle(m.heading))
        if self._fused and self._ekf.cov is not None:
            self._ekf.reset(m.quality)
        self._activate(cid)
        return cid

    def _anchor_pending(self) -> None:
        """After the map's upkeep (a switch or a new place cell changes the frame, not the
        pose): the pose the pending closure's next prediction starts from."""
        p = self._pending
        if p is not None:
            self._pending = _PendingClosure(
                p.cell, p.match, self._active, self._pos.copy(), self._heading, p.count
            )

    def _follow_closure(self, ctx: Context, current_quality: float) -> int | None:
        """One confirmation of the pending closure (``GraphParams.closure_steps``): the movement
        since the last one, turned into the candidate's frame, predicts the pose there, and the
        grid match must find it. The linked id once it has held long enough, else None (and the
        closure is dropped when the match fails)."""
        gp = self.params.graph
        p = self._pending
        self._pending = None
        if p is None or self._lost or p.active != self._active or p.cell == self._active:
            return None
        if p.cell in self._within_hops(self._active, gp.min_hops - 1):
            return None  # already joined by the graph: tracking follows it
        # the candidate's frame relative to the active one's
        rot = float(wrap_angle(p.match.heading - p.heading))
        c, s = math.cos(rot), math.sin(rot)
        d = self._pos - p.position
        expected = p.match.position + np.array([c * d[0] - s * d[1], s * d[0] + c * d[1]])
        heading = self._heading + rot
        module = self.primary
        candidate = self.graph[p.cell]
        idx, hs = self.head_direction.window(
            heading, self.params.head_direction.tracking_window_deg
        )
        m = module.localise(
            ctx.types,
            ctx.xy,
            hs,
            idx,
            expected,
            module.params.tracking_radius,
            place_cell=candidate,
        )
        if m is None:
            return None
        overlap, quality = self._overlap_quality(ctx, candidate, m)
        held = (
            float(np.hypot(*(m.position - expected))) <= gp.closure_radius
            and abs(float(wrap_angle(m.heading - heading))) <= math.radians(gp.closure_heading_deg)
            and overlap >= gp.min_overlap
            and quality >= max(gp.confirm_min_quality, gp.confirm_ratio * current_quality)
            and not module.is_border(m.position)
        )
        if not held:
            return None
        if p.count + 1 < gp.closure_steps:
            self._pending = _PendingClosure(
                p.cell, m, self._active, self._pos.copy(), self._heading, p.count + 1
            )
            return None
        return self._close_loop(p.cell, m)

    def _recognition_gate(self):
        """Where each candidate place cell expects the agent: (ids, expected positions (K, 2),
        drift bounds (K,), expected heading per id, and a function giving the map position a
        match implies), or None without candidates.

        From the relaxed poses when the map has them (the candidate's pose inverse applied to
        the agent's map pose; the bound grows with the distance dead-reckoned since the last
        accepted closure); otherwise from the graph's shortest sequences (Eq. 3 sums, the bound
        growing with the length of the sequence)."""
        gp = self.params.graph
        mp = self.map_relaxation
        if mp is not None and mp.in_map(self._active):
            near = self._within_hops(self._active, gp.min_hops - 1)
            ids_a, poses = mp.map_arrays()
            keep = ~np.isin(ids_a, np.fromiter(near, dtype=np.int64, count=len(near)))
            ids_a, poses = ids_a[keep], poses[keep]
            if ids_a.size == 0:
                return None
            agent = mp.agent_pose(self._active, self._pos, self._heading)
            local = se2_relative(poses, agent[None, :])  # (K, 3) the agent in each candidate
            bound = gp.drift_bound + gp.drift_per_bu * mp.since_closure
            bounds = np.full(ids_a.size, bound)
            ids = ids_a.tolist()
            heads = dict(zip(ids, local[:, 2].tolist(), strict=True))
            pose_of = dict(zip(ids, poses, strict=True))

            def implied_map(cid: int, m: ModuleMatch) -> np.ndarray:
                return se2_compose(pose_of[cid], np.array([*m.position, m.heading]))[:2]

            return ids, local[:, :2], bounds, heads, implied_map
        reach = self.graph.reach_table(self._active)
        keep = (reach.ids != self._active) & (reach.hops >= gp.min_hops)
        ids = reach.ids[keep].tolist()
        if not ids:
            return None
        # the gate, for all place cells at once: the agent's expected position in each
        positions = reach.position[keep]
        bounds = gp.drift_bound + gp.drift_per_bu * reach.length[keep]
        heads = dict.fromkeys(ids, self._heading)
        position_of = dict(zip(ids, positions, strict=True))

        def implied_sums(cid: int, m: ModuleMatch) -> np.ndarray:
            # where this match puts the agent, in the active place cell's frame
            return position_of[cid] + m.position

        return ids, self._pos[None, :] - positions, bounds, heads, implied_sums

    def _within_hops(self, source: int, hops: int) -> set[int]:
        """The place cells at most ``hops`` edges from ``source`` (itself included)."""
        seen = {source}
        frontier = [source]
        for _ in range(max(hops, 0)):
            nxt = []
            for a in frontier:
                for b in self.graph.neighbours(a):
                    if b not in seen:
                        seen.add(b)
                        nxt.append(b)
            frontier = nxt
        return seen

    def _link_information(self, quality: float) -> np.ndarray:
        """A link's information from the grid match that made it (``MapRelaxationParams``)."""
        return link_information(
            self.params.relaxation,
            self.primary.params.spacing,
            self.head_direction.params.n_cells,
            quality,
        )

    def _with_pose_covariance(self, info: np.ndarray) -> np.ndarray:
        """A link's information ``info`` (the grid match's rule) with the fused pose's covariance
        in the active place cell's frame added to its covariance: a new place cell's frame is
        placed at that pose, and a loop closure is measured from it (``info`` as it is without
        self-motion). The rule stays in the sum for the errors a place cell's context shares
        with all its matches, which the filter does not see."""
        if not self._fused or self._ekf.cov is None:
            return info
        cov = self._ekf.cov[:3, :3]
        out = np.linalg.inv(0.5 * (cov + cov.T) + np.linalg.inv(info))
        return 0.5 * (out + out.T)

    def _distinct(
        self, module: GridModule, ctx: Context, m: ModuleMatch, place_cell: PlaceCell
    ) -> bool:
        """Whether the match in ``place_cell`` beats itself shifted by each of the recognition's
        ``distinct_shifts`` in 8 directions."""
        gp = self.params.graph
        return _distinct(module, ctx, m, place_cell, gp.distinct_shifts, gp.distinct_ratio)

    def _overlap_quality(
        self, ctx: Context, pc: PlaceCell, match: ModuleMatch
    ) -> tuple[float, float]:
        """(fraction of observed cues overlapping ``pc``'s context at the matched pose, Eq. 5
        activity per overlapping cue)."""
        seen = _transformed_xy(ctx.xy, match.heading, match.position)  # (N, 2) in pc's frame
        if len(pc) == 0 or seen.shape[0] == 0:
            return 0.0, 0.0
        d2 = np.sum((seen[:, None, :] - pc.xy[None, :, :]) ** 2, axis=-1)  # (N, M)
        covered = int(np.count_nonzero(d2.min(axis=1) <= self.params.graph.overlap_radius**2))
        return covered / seen.shape[0], match.score / max(covered, 1)


@dataclass(frozen=True)
class _Hypothesis:
    """While lost: a place cell the view may be in, the match there, and the fragment's pose
    when the match last fitted where the fragment's movement put it; ``count`` confirmations so
    far."""

    cell: int
    match: ModuleMatch
    fragment_cell: int | None
    fragment_position: np.ndarray
    fragment_heading: float
    count: int
    travel: float = 0.0
    """BU the hypothesis has held over: the distance moved, and turns at
    ``RelocalisationParams.turn_distance`` BU per radian."""
    misses: int = 0
    """Steps in a row it has not confirmed (``RelocalisationParams.confirm_misses``); while
    the match is off where the fragment's movement puts it, the pose kept is the last that
    fitted."""


@dataclass(frozen=True)
class _PendingClosure:
    """A recognised place cell not linked yet: the latest match in it, the active place cell
    and the agent's pose there when it was made, and ``count`` confirmations so far."""

    cell: int
    match: ModuleMatch
    active: int | None
    position: np.ndarray
    heading: float
    count: int


@dataclass
class _LastView:
    """A step's view and the pose it was seen at."""

    context: Context
    heading: float
    position: np.ndarray
    """In ``cell``'s frame."""
    cell: int


@dataclass
class _FrameRefinement:
    """A new place cell ``child`` made from ``parent`` at ``link`` (its origin in the parent's
    frame): the views left to take; the views taken (context, heading and position in the
    child, the child's match quality); the parent's context as it was from each view on
    (first view, a copy of the parent)."""

    parent: int
    child: int
    link: np.ndarray
    steps_left: int
    views: list[tuple[Context, float, np.ndarray, float]] = field(default_factory=list)
    parents: list[tuple[int, PlaceCell]] = field(default_factory=list)


_EIGHT_DIRECTIONS = np.array(
    [[np.cos(a), np.sin(a)] for a in np.arange(8) * (np.pi / 4.0)]
)
"""Unit vectors every 45 degrees (the distinctness probes of recognition)."""


def _transformed_xy(xy: np.ndarray, angle: float, offset: np.ndarray) -> np.ndarray:
    """``Context(types, xy).transformed(angle, offset).xy`` without building the two Contexts
    (the same operations, so the same bits): cues of a validated Context, moved every step."""
    offset = np.asarray(offset, dtype=np.float64).reshape(2)
    if not (math.isfinite(angle) and math.isfinite(offset[0]) and math.isfinite(offset[1])):
        raise ContextError(f"transform by {angle!r}, {offset.tolist()} is not finite")
    c, s = np.cos(angle), np.sin(angle)
    rot = np.array([[c, -s], [s, c]])
    return xy @ rot.T + offset


def _distinct(
    module: GridModule,
    ctx: Context,
    m: ModuleMatch,
    place_cell: PlaceCell,
    shifts: tuple[float, ...],
    ratio: float,
) -> bool:
    """Whether the match in ``place_cell`` beats itself shifted by each of ``shifts`` (BU) in 8
    directions by the factor ``ratio``: an alias one or two blocks away is not a place."""
    if not shifts:
        return True
    d = np.asarray(shifts, dtype=np.float64)
    probes = m.position + (d[:, None, None] * _EIGHT_DIRECTIONS[None]).reshape(-1, 2)
    around = module.score(ctx.types, ctx.xy, np.array([m.heading]), probes, place_cell)[0]
    return bool(np.max(around) < ratio * m.score)


def _overlap(seen: np.ndarray, stored: np.ndarray, radius2: float) -> float:
    """The fraction of cues ``seen`` (N, 2) with a cue of ``stored`` (M, 2) within the squared
    distance ``radius2`` (0 when either is empty)."""
    if seen.shape[0] == 0 or stored.shape[0] == 0:
        return 0.0
    d2 = np.sum((seen[:, None, :] - stored[None, :, :]) ** 2, axis=-1)  # (N, M)
    return int(np.count_nonzero(d2.min(axis=1) <= radius2)) / seen.shape[0]


def _within(ctx: Context, limit: float | None) -> Context:
    """The cues of ``ctx`` at most ``limit`` BU from the agent (all of them for None): the one
    distance filter behind ``max_cue_distance``, ``max_match_distance`` and
    ``max_update_distance``."""
    if limit is None or not len(ctx):
        return ctx
    return ctx.subset(np.hypot(ctx.xy[:, 0], ctx.xy[:, 1]) <= limit)


def _as_switch(name: str, value: object) -> bool:
    """A runtime switch must be a bool (a truthy string would silently switch it on)."""
    if not isinstance(value, bool | np.bool_):
        raise ParameterError(f"Navigator.{name} must be True or False, got {value!r}")
    return bool(value)


def _as_context(context: object) -> Context:
    """Accept a Context, or (types, xy) arrays validated into one; anything else is an error."""
    if isinstance(context, Context):
        return context
    if isinstance(context, tuple) and len(context) == 2:
        return Context(np.asarray(context[0]), np.asarray(context[1]))
    raise ContextError(
        f"Navigator.step expects a Context or a (types, xy) pair, got {type(context).__name__}"
    )
