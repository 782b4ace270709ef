"""The model's parameters: one frozen, validated dataclass per component (Sec. 4-5 of the paper).

Defaults are the paper's where it gives them (cited to the section) and our reading of it
(``docs/interpretation.md``) where it does not. Override with ``dataclasses.replace``.
Lengths are in block units (BU), angles in degrees unless the name says otherwise.
"""

from __future__ import annotations

import functools
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

from predinav.errors import PredinavError


class ParameterError(PredinavError, ValueError):
    """A model parameter is out of range; the message names the field."""


KernelKind = Literal["reference", "numpy", "fast"]
"""Which implementation of Eq. 5 a grid module uses: the plain reference of ``kernels.py``, the
vectorised windowed NumPy one, or the compiled kernels of ``fast_kernels.py`` (default: the same
argmax and scores to 1e-9 on the model's windowed searches, about three times faster)."""

Pairing = Literal["sum", "nearest"]
"""How Eq. 5 pairs the cues: every same-type pair ("sum", as printed) or each observed cue with its
nearest stored cue ("nearest"; see ``GridModuleParams.pairing``)."""


def renamed_fields(**old_to_new: str):
    """Class decorator: a frozen dataclass keeps accepting (and reading) its fields' former names,
    with a DeprecationWarning, so that scripts written against them go on working. The mapping is
    kept as ``__renamed_fields__`` for readers of saved parameters (``store.params_json``)."""

    def wrap(cls: type) -> type:
        init = cls.__init__

        @functools.wraps(init)
        def __init__(self, *args: Any, **kwargs: Any) -> None:
            for old, new in old_to_new.items():
                if old in kwargs:
                    if new in kwargs:
                        raise ParameterError(
                            f"{cls.__name__}: give {new} or its former name {old}, not both"
                        )
                    warnings.warn(
                        f"{cls.__name__}.{old} is now called {new}",
                        DeprecationWarning,
                        stacklevel=2,
                    )
                    kwargs[new] = kwargs.pop(old)
            init(self, *args, **kwargs)

        def former(new: str, old: str) -> property:
            def get(self: Any) -> Any:
                warnings.warn(
                    f"{cls.__name__}.{old} is now called {new}", DeprecationWarning, stacklevel=2
                )
                return getattr(self, new)

            return property(get, doc=f"Former name of ``{new}`` (deprecated).")

        cls.__init__ = __init__
        for old, new in old_to_new.items():
            setattr(cls, old, former(new, old))
        cls.__renamed_fields__ = dict(old_to_new)
        return cls

    return wrap


def _positive(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
        raise ParameterError(f"{owner}.{name} must be a positive finite number, got {value!r}")


def _non_negative(owner: str, name: str, value: float) -> None:
    if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
        raise ParameterError(f"{owner}.{name} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class HeadDirectionParams:
    """Head direction cells (Sec. 4.2): N_H cells covering [0, 2 pi) uniformly.

    Tracking searches ``tracking_window_deg`` either side of the predicted heading
    (``docs/interpretation.md``, "Predictive tracking"); recognition and relocalisation search
    all ``n_cells``.
    """

    n_cells: int = 360
    """Number of head direction cells, one per degree (Sec. 4.2; ``docs/interpretation.md``)."""
    tracking_window_deg: float = 12.0
    """Half-width of the searched heading window around the predicted heading while tracking.
    It must cover one step of turning (the scenarios turn 5 degrees per step) plus the error of
    extrapolating the last turn when a turn starts or stops."""
    recognition_window_deg: float = 6.0
    """Half-width of the heading window when a gated candidate place cell is checked (Sec. 4.6).
    All place cells share the allocentric frame of the head direction cells, so only the heading
    drift accumulated since the candidate was recorded has to be searched (about 1-3 degrees
    around the loop). Measured: at 20 degrees, 1 closure in 20 runs of ``loop`` took a rotated
    alias (9 degrees off, 1.2 BU); at 6 degrees none did, with the same closure rate (20/20)."""
    wide_search_ratio: float = 0.0
    """When the tracking match's quality falls below this fraction of the previous step's, every
    head direction cell is searched again around the predicted position, and the better match
    is kept: a turn faster than the tracking window, or a turn the prediction missed (a real
    robot turns on the spot between two scans). 0: never (the simulated agents turn smoothly)."""
    min_heading_cues: int = 0
    """A view of fewer cues than this (within ``max_match_distance``) is matched at the
    predicted heading only: it measures the position, not the heading. A few cues within
    alpha' of their stored partners leave a rotation of alpha' over their distance unpaid, and
    the heading then runs to the window's edge step after step (traced under the rat's path:
    views of 3 cues, facing a wall, turned the estimate by 12 degrees a step, and the place
    cells made after those turns kept it). 0: every view measures both. Measured with 5 against
    0: the rat (seeds 0-9) 0.68 BU mean over the seeds against 0.87, foraging 0.66 against
    0.67, ``loop`` the same, but the generated ``rooms`` worlds 1.68 BU median against 1.15
    (worst max 37.7 against 12.2): a planned route turns on the spot facing a wall, and the
    turn it makes there is then not seen."""

    def __post_init__(self) -> None:
        if not isinstance(self.min_heading_cues, int) or self.min_heading_cues < 0:
            raise ParameterError(
                "HeadDirectionParams.min_heading_cues must be an int >= 0, "
                f"got {self.min_heading_cues!r}"
            )
        if not isinstance(self.n_cells, int) or self.n_cells < 4:
            raise ParameterError(
                f"HeadDirectionParams.n_cells must be an int >= 4, got {self.n_cells!r}"
            )
        _non_negative("HeadDirectionParams", "tracking_window_deg", self.tracking_window_deg)
        _non_negative("HeadDirectionParams", "recognition_window_deg", self.recognition_window_deg)
        if not 0.0 <= self.wide_search_ratio <= 1.0:
            raise ParameterError(
                "HeadDirectionParams.wide_search_ratio must be in [0, 1], "
                f"got {self.wide_search_ratio!r}"
            )
        if self.tracking_window_deg > 180 or self.recognition_window_deg > 180:
            raise ParameterError("HeadDirectionParams windows must be at most 180 degrees")

    @property
    def resolution_deg(self) -> float:
        """Angle between two neighbouring head direction cells."""
        return 360.0 / self.n_cells


@renamed_fields(update_max_distance="max_update_distance")
@dataclass(frozen=True)
class PlaceCellParams:
    """Place cells (Sec. 4.3, Eq. 1 and 4) and their context update (end of Sec. 4.4)."""

    alpha: float = 1.5
    """alpha of f1 in Eq. 4, in BU. The paper's alpha = 15 is in its context image's units; at 10
    image units per BU this is 1.5 BU, so a place field covers a 3.3 BU module (Sec. 5.1)."""
    normalisation: Literal["max_self", "geometric"] = "max_self"
    """How Eq. 4 is brought into [-1, 1] (Sec. 4.3): divide by the larger of the two contexts'
    self-similarities ("max_self", see ``docs/interpretation.md``) or by their geometric mean;
    both give exactly 1 for identical contexts. The result is clipped to [-1, 1]."""
    context_update: bool = True
    """Add newly seen cues to the active place cell's context (Sec. 4.4). Sec. 5.5 turns it off."""
    merge_radius: float = 0.3
    """A cue seen from a known pose is added only when no stored cue of the same type lies within
    this radius (BU) of it, so that a cue seen again is not stored twice."""
    max_update_distance: float = 8.0
    """Only cues nearer than this (BU) to the agent are added: far cues are the least precise
    (tanh depth, Sec. 5.1) and would carry the largest errors into the stored context."""
    update_min_quality: float = 0.5
    """The update runs only when the grid match quality (matched fraction of observed cues) is at
    least this, so that a doubtful pose does not write wrong cues into memory."""
    average_cues: bool = False
    """Context update by averaging too: a stored cue seen again from a known pose moves to the
    running mean of its observations (up to ``average_cap`` of them), so that the noise of the
    single view a place cell was created from fades."""
    average_cap: int = 20
    """Observations a stored cue's running mean gives weight to (later ones weigh 1/cap)."""
    max_cues: int = 400
    """Size cap of a stored context: the context update adds cues at every step, and the cost of
    Eq. 4 and 5 grows with them (the paper sets no cap). It bounds all-round contexts too."""
    all_round: bool = False
    """All-round contexts: the context update also grows the contexts of the place cells the
    graph puts near the agent, not only the active one's, so that a place cell recorded facing
    one way (180 degree field of view) learns the other sides as the agent passes it facing
    other ways, and can then track and be recognised from them. Each such place cell first
    localises the view itself (Eq. 2 in the tracking windows around the pose its link predicts);
    only a pose that agrees with the prediction (``all_round_tolerance``,
    ``all_round_heading_deg``) on a view that overlaps its context (``all_round_min_overlap``,
    with a quality of at least ``update_min_quality`` on the overlapping cues) writes the cues
    new to it, moved into its frame with that pose. Off (the default for now): the paper's model
    (Sec. 4.4: only the active place cell learns). Measured with the default noise, seeds 0-2:
    driving ``loop`` backwards after exploring it lays 16-18 new place cells instead of 53 (of
    54), with 9-11 recognitions, all right, instead of 1-5; the drift experiment's figures are
    unchanged. In generated office floors (``generate:rooms:3``), whose rooms repeat, it doubles
    the wrong recognitions: an all-round context overlaps a view from any side, so recognition
    is left with the grid match alone to reject an alias. A step costs about 20 % more."""
    all_round_radius: float = 3.0
    """BU: place cells whose centre the graph puts this near the agent are updated (about two
    place cells either way at the default spacing). Facing away from where a place cell was
    recorded, the view overlaps its context only from a block or two away."""
    all_round_cells: int = 2
    """At most this many place cells besides the active one are localised per step (the nearest
    first, among those whose context the view would extend): the cost of a step stays bounded."""
    all_round_tolerance: float = 0.15
    """BU: the view's localisation in the place cell must lie this near the pose its link
    predicts (half a grid spacing; an alias of the 1 BU block walls lies far outside)."""
    all_round_heading_deg: float = 3.0
    """And its heading this near the active place cell's estimate (the frames share the head
    direction cells' orientation, up to the heading drift between them)."""
    all_round_min_overlap: float = 0.2
    """The fraction of observed cues that must overlap the place cell's context at the predicted
    and at the localised pose (a stored cue within ``GraphParams.overlap_radius``)."""

    def __post_init__(self) -> None:
        _positive("PlaceCellParams", "alpha", self.alpha)
        _positive("PlaceCellParams", "merge_radius", self.merge_radius)
        _positive("PlaceCellParams", "max_update_distance", self.max_update_distance)
        _non_negative("PlaceCellParams", "update_min_quality", self.update_min_quality)
        if self.normalisation not in ("max_self", "geometric"):
            raise ParameterError(
                f"PlaceCellParams.normalisation must be 'max_self' or 'geometric', "
                f"got {self.normalisation!r}"
            )
        if not isinstance(self.average_cap, int) or self.average_cap < 1:
            raise ParameterError(
                f"PlaceCellParams.average_cap must be an int >= 1, got {self.average_cap!r}"
            )
        if not isinstance(self.max_cues, int) or self.max_cues < 1:
            raise ParameterError(
                f"PlaceCellParams.max_cues must be an int >= 1, got {self.max_cues!r}"
            )
        for name in ("context_update", "all_round"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"PlaceCellParams.{name} must be a bool")
        _positive("PlaceCellParams", "all_round_radius", self.all_round_radius)
        _positive("PlaceCellParams", "all_round_tolerance", self.all_round_tolerance)
        _non_negative("PlaceCellParams", "all_round_heading_deg", self.all_round_heading_deg)
        cells = self.all_round_cells
        if isinstance(cells, bool) or not isinstance(cells, int) or cells < 1:
            raise ParameterError(
                f"PlaceCellParams.all_round_cells must be an int >= 1, got {self.all_round_cells!r}"
            )
        if not 0.0 <= self.all_round_min_overlap <= 1.0:
            raise ParameterError(
                "PlaceCellParams.all_round_min_overlap must be in [0, 1], "
                f"got {self.all_round_min_overlap!r}"
            )


@dataclass(frozen=True)
class GridModuleParams:
    """One grid cell module (Sec. 4.4-4.5, Eq. 2 and 5; 11 x 11 and 0.3 BU from Sec. 5.1-5.2)."""

    __absent_defaults__: ClassVar[dict[str, Any]] = {"steady_radius": None, "heading_weight": 0.0}
    """Saved before the steady window and the heading prior existed: the model that saved them
    searched ``tracking_radius`` on every step, by the pure argmax."""

    size: int = 11
    """Cells per side of the toroidal module (Sec. 5.1: 11 x 11); odd, so that a centre exists."""
    spacing: float = 0.3
    """Distance between neighbouring grid cells in BU (Sec. 5.2: 0.3 BU is the best compromise)."""
    alpha_prime: float = 0.4
    """alpha' of f2 in Eq. 5, in BU (the paper's 4 image units; a little wider than the spacing)."""
    orientation_deg: float = 0.0
    """Orientation of the module's lattice in the allocentric frame (Sec. 3.1: modules differ in
    spacing and orientation)."""
    tracking_radius: int = 2
    """While tracking, only grid cells within this toric Chebyshev distance of the predicted cell
    compete (Sec. 3.3, 4.7: "only elements close to the predicted position")."""
    steady_radius: int | None = 1
    """The window on a step that stays in the frame of the step before (None: ``tracking_radius`` on
    every step, the paper's model). There the prediction errs only by how much the movement changed
    in one step (0.1 BU at most at the simulator's 0.05 BU a step); on the first step in a frame (a
    place cell made, switched to, recognised or re-anchored) it also carries that frame's link
    error, and after a step whose view was not matched (none seen, none that fitted, one the
    self-motion's gate refused) the error of the prediction carried on: ``tracking_radius`` applies
    there. The walls of unit blocks repeat every BU, and the wider window, with the barycentre and
    the refinement around its best cell, reaches the alias one block away: under animal motion the
    estimate jumped by exactly 1 BU within one step and one place cell. Only the primary module's
    own match uses it (the other modules and the matches in neighbours and candidates keep
    ``tracking_radius``). Measured in ``arena`` (600 s, seeds 0-9) against None: the Sargolini rat
    0.87 BU mean over the seeds against 1.02, RatInABox foraging 0.67 against 1.35; the 60
    generated worlds' mean error medians 1.15 / 0.88 / 0.25 BU (rooms / maze / arena) against 1.27
    / 1.25 / 0.26, worst max 12.2 against 16.7, 27 wrong closures against 33; ``loop`` the same at
    both noises. A window of 1 on every step (``tracking_radius = 1``) gave foraging 0.95 and the
    rat, whose frames change more often, 1.14."""
    refinement: bool = True
    """Fine joint refinement of heading and position around the coarse maximum (the paper's
    interpolation, Sec. 4.4; ``docs/interpretation.md``, "Grid cells"):
    the heading error made at each new place cell is what accumulates."""
    refine_levels: tuple[tuple[float, float, float, float], ...] = (
        (1.0, 0.25, 0.15, 0.05),
        (0.25, 0.05, 0.05, 0.01),
    )
    """Coarse-to-fine refinement passes, each (heading half-span deg, heading step deg, position
    half-span BU, position step BU), centred on the previous pass's maximum (the first one on the
    3 x 3 barycenter and the best head direction cell)."""
    least_squares: bool = False
    """After the refinement, align the matched cue pairs by weighted least squares (each observed
    cue with its nearest stored cue of the same type within alpha', weighted by f2): the
    continuous optimum of the same matching, free of the refinement's step sizes."""
    least_squares_iterations: int = 3
    kernel: KernelKind = "fast"
    """The implementation of Eq. 5 used by this module (see ``KernelKind``)."""
    pairing: Pairing = "sum"
    """How Eq. 5 pairs cues: "sum" over every same-type pair (as printed), or "nearest": each
    observed cue with its nearest stored cue only. For dense range data (cues along every wall,
    as a laser scan gives) "nearest" keeps the score from growing with the density of the stored
    samples, which is highest where the place cell was recorded and would pull estimates back."""
    field_resolution: float | None = None
    """Raster step (BU) of the compiled kernel's score fields for the nearest pairing (None:
    alpha' / 8). A look-up is within ``field_resolution / (sqrt(2) alpha')`` of the exact f2."""
    prediction_weight: float = 0.0
    """Weight of the path-integration prediction in Eq. 2's competition (0: the paper's pure
    argmax): a grid cell at distance d from the predicted position loses
    ``prediction_weight * n_observed * (d / spacing)^2`` of activity. Where the view leaves the
    position undetermined (along a corridor with no features) the prediction then decides,
    instead of whichever cell of an even tie comes first."""

    heading_weight: float = 0.001
    """Weight of the predicted heading in the tracking search (0: none, the paper's pure
    argmax): a head direction cell d degrees from the prediction loses
    ``heading_weight * n_observed * d^2`` of activity, as ``prediction_weight`` does for
    position. Where the view barely constrains the turn (a few cues close by, each within
    alpha' of a partner over many headings: an animal turning with its nose to a wall) the
    prediction then decides the heading, not the edge of a flat ridge of the window; a view
    that sees its turn pays the prior many times over (a 10 degree turn costs 0.1 per cue, a
    cue 3 BU away moves 0.5 BU). Recognition and the wide search keep the pure argmax, and so
    does a step with self-motion (the fusion weighs the prediction against the view already).

    Measured against 0 (vision only, default noise unless said): under the rat's path
    (``track arena --motion sargolini``, seeds 0-9) mean error 0.65 BU over the seeds against
    0.87 (the worst max 6.4 BU against 10.9; 24 wrong recognitions against 20), under
    RatInABox's foraging 0.64 against 0.67 (worst max 4.1 against 7.9; 27 wrong against 17);
    in generated worlds (20 of each kind) median mean errors 0.81 / 0.77 / 0.29 BU in rooms /
    mazes / arenas (1.15 / 0.88 / 0.25), worst max 10.1 BU (12.2), 15 wrong closures (27), 10
    runs lost (15); ``loop`` 0.202 / 0.840 BU (0.209 / 0.544), at 1 degree / 2 % noise 0.449 /
    1.709 BU but 6 loops of 10 closed (0.541 / 1.838, 9). 0.0005 did worse in the rooms (median
    1.55 BU), 0.002 under the rat (seed 7 lost its heading: 2.89 BU, 55 wrong recognitions). The
    laser's ``building_params`` keep 0: the robot turns up to 172 degrees between two scans
    (with 0.001 its scans alone gave an ATE of 12.2 m against 10.1)."""

    def __post_init__(self) -> None:
        if not isinstance(self.size, int) or self.size < 5 or self.size % 2 == 0:
            raise ParameterError(
                f"GridModuleParams.size must be an odd int >= 5, got {self.size!r}"
            )
        _positive("GridModuleParams", "spacing", self.spacing)
        _positive("GridModuleParams", "alpha_prime", self.alpha_prime)
        if not math.isfinite(self.orientation_deg):
            raise ParameterError("GridModuleParams.orientation_deg must be finite")
        if not isinstance(self.tracking_radius, int) or not 1 <= self.tracking_radius <= self.half:
            raise ParameterError(
                f"GridModuleParams.tracking_radius must be an int in [1, {self.half}], "
                f"got {self.tracking_radius!r}"
            )
        if self.steady_radius is not None and (
            not isinstance(self.steady_radius, int)
            or not 1 <= self.steady_radius <= self.tracking_radius
        ):
            raise ParameterError(
                "GridModuleParams.steady_radius must be None or an int in "
                f"[1, tracking_radius = {self.tracking_radius}], got {self.steady_radius!r}"
            )
        for level in self.refine_levels:
            if len(level) != 4 or any(not math.isfinite(v) or v <= 0 for v in level):
                raise ParameterError(
                    "GridModuleParams.refine_levels items must be 4 positive numbers "
                    f"(heading span, heading step, position span, position step), got {level!r}"
                )
        if self.pairing not in ("sum", "nearest"):
            raise ParameterError(
                f"GridModuleParams.pairing must be 'sum' or 'nearest', got {self.pairing!r}"
            )
        _non_negative("GridModuleParams", "prediction_weight", self.prediction_weight)
        _non_negative("GridModuleParams", "heading_weight", self.heading_weight)
        if self.field_resolution is not None:
            _positive("GridModuleParams", "field_resolution", self.field_resolution)

        if self.kernel not in ("reference", "numpy", "fast"):
            raise ParameterError(
                "GridModuleParams.kernel must be 'reference', 'numpy' or 'fast', "
                f"got {self.kernel!r}"
            )

    @property
    def half(self) -> int:
        """Toric Chebyshev distance of the border cells from the centre (5 for 11 x 11)."""
        return self.size // 2

    @property
    def extent(self) -> float:
        """Distance (BU) from the centre to the border cells along an axis (1.5 BU by default)."""
        return self.half * self.spacing


@dataclass(frozen=True)
class GraphParams:
    """The navigation graph (Sec. 4.6-4.7): recognition, switching, disconnection."""

    __absent_defaults__: ClassVar[dict[str, Any]] = {"refine_steps": 0}
    """What a field is when saved parameters lack it (see ``NavigatorParams``)."""

    recognition: bool = True
    """Check for known place cells at border events before creating one (Sec. 4.6)."""
    recognition_threshold: float = 0.1
    """Eq. 1 activity (in [-1, 1]) a candidate needs to be considered recognised (Sec. 4.6)."""
    confirm_ratio: float = 0.7
    """The candidate's grid match quality must reach this fraction of the active place cell's, so
    that a weak similarity (Eq. 4 discriminates poorly in block worlds) is not taken for a loop."""
    confirm_min_quality: float = 0.3
    """And at least this, in absolute terms (matched fraction of the overlapping cues)."""
    overlap_radius: float = 0.5
    """An observed cue overlaps a candidate's context when, at the matched pose, a stored cue of
    any type lies within this distance (BU). The candidate's match quality is measured on the
    overlapping cues: coming back from another direction, the agent sees parts of the place that
    its place cell never stored (180 degree field of view), which is no evidence against it."""
    min_overlap: float = 0.3
    """The fraction of observed cues that must overlap the candidate's context."""
    max_candidates: int = 6
    """At most this many gated candidates (the most active first) are confirmed per event."""
    drift_bound: float = 0.5
    """The drift bound (BU) the graph's estimate of a place cell may be off by, plus
    ``drift_per_bu`` per BU of the graph path to it (drift accumulates along the path). A
    candidate is gated in when the agent's expected position in it lies within the module's
    extent plus this bound, and confirmed only if the grid match puts the agent within this
    bound of the expected position: an alias one or two blocks away (walls of unit blocks repeat
    every BU) is rejected even when it matches well."""
    drift_per_bu: float = 0.01
    """Growth of the drift bound with the length of the graph path to the candidate."""
    support_radius: float = 0.5
    """Candidates whose matches put the agent within this distance (BU) of each other support
    each other; the most supported confirmed candidate is linked (then the best match)."""
    min_support: int = 0
    """A candidate is linked only if at least this many other confirmed candidates put the agent
    within ``support_radius`` of where it does (0: the best supported one is linked, Sec. 4.6 as
    we read it). Where place cells are dense (a laser's, renewed every few scans) the cells
    around a true loop closure agree, and a lone alias is refused."""
    distinct_shifts: tuple[float, ...] = ()
    """A candidate's match must be distinct: the same view shifted by each of these distances
    (BU) in any of 8 directions must score below ``distinct_ratio`` of it (empty: no test).
    Along a corridor every place looks alike, and an alias a door or two away matches as well
    as the truth."""
    distinct_ratio: float = 0.9
    closure_steps: int = 0
    """A recognised place cell is linked only once the view has gone on matching it for this
    many steps while the agent moves on: each step, the movement the agent's own tracking
    measured, turned into the candidate's frame, predicts the pose there, and the grid match in
    the candidate must find it (``closure_radius``, ``closure_heading_deg``, and the overlap and
    quality a recognition needs). Meanwhile the border event creates a new place cell as if
    nothing had been recognised, and the closure links the place cell active when it holds. An
    alias that fits the view from one spot drifts off it as the agent moves; the place itself
    does not. 0 (the default): link at the border event (Sec. 4.6 as printed). Measured with
    10 steps, ``distinct_shifts = (1.0, 2.0)``, relaxation and all-round contexts on, in
    generated worlds (rooms, maze and arena, seeds 100-104; there with a radius of 0.15 BU and
    3 degrees): 33 closures, 5 wrong, instead of
    57, 16 wrong; on ``loop`` (drift experiment, 5 runs) the same 5 right closures and a mean
    error of 0.218 BU instead of 0.215 (the closure comes half a block later); with the
    ``arena``'s Sargolini path, 22 closures, 8 wrong, and a mean error of 13.9 BU instead of
    24, 11 wrong and 9.1 BU. Wrong closures remain, and the drift experiment's mean error does
    not improve, so it stays off."""
    closure_radius: float = 0.3
    """BU: each step's match in the candidate must lie this near the predicted position (one
    grid spacing: two matches of the same place differ by up to about half of it, measured on
    the synthetic ring of the tests; an alias of the 1 BU block walls lies farther)."""
    closure_heading_deg: float = 6.0
    """And its heading this near the predicted heading (the recognition's own heading window,
    ``HeadDirectionParams.recognition_window_deg``)."""
    recognition_radius: float | None = None
    """A candidate is linked only if the match puts the agent within this distance (BU) of the
    candidate's centre (None: anywhere inside its module, not at a border cell). A place is
    recognised best where it was recorded; farther away, less of the view is shared."""
    refine_steps: int = 8
    """After a place cell is made, the view is matched in the place cell it was made from as
    well for this many steps; the median disagreement of the two (the pose in the parent
    against the link and the pose in the new one) re-anchors the new place cell's frame once:
    its stored cues, its recorded heading and the agent's pose turned and shifted. A new frame
    is the estimate of one moment, whose error every later place cell inherits (at 1 degree /
    2 % noise on ``loop`` the heading drifts about 0.5 degrees per place cell); several views
    of the same two places measure the link several times. Matches in the parent below half
    the new place cell's quality are not counted, and the refinement is dropped when the new
    place cell stops being active or gains a second link first, or while the model is lost or
    a recognised place waits for its confirmations (``closure_steps``); one under way is not
    saved with a map. Not with self-motion: the fused pose holds the frame better than the
    views alone (on with the simulated wheels, ``loop`` fused gave 0.313 / 1.144 BU against
    0.153 / 0.484). 0: the paper's model (and that of parameters saved before this field
    existed).

    Measured with 8 against 0, vision only, the default noise unless said: under the rat's
    path (``track arena --motion sargolini``, seeds 0-9) mean error 1.93 BU over the seeds
    against 2.54 (6 seeds of 10 lower by 0.2-4.2 BU, 4 higher by 0.2-3.1; seed 0 1.83 against
    0.87); under RatInABox's foraging (seeds 0-9) 1.50 against 1.75 (4 lower by 1.0-2.8 BU, 6
    higher by 0.02-2.35); on ``loop`` at 1 degree / 2 % (seeds 0-9) 0.54 / 1.84 BU, 9 of 10
    loops closed, none wrong (1.08 / 4.22, 3 of 10); at the default noise (seeds 0-4) 0.21 /
    0.54 (0.18 / 0.54), every closure within 0.54 BU; in generated worlds (20 of each kind)
    median mean errors 1.40 / 1.25 / 0.26 BU in rooms / mazes / arenas (2.08 / 2.27 / 0.30),
    worst max 16.7 BU (19.6), 18 runs of 60 lost (25); Killian from scans ATE 10.1 m (14.5)
    but RPE 4.0 % (3.7); kidnaps as without. 16 did better under animal motion and in the
    worlds but worse on ``loop`` (0.225 BU), 12 worse on ``loop`` still (0.231): one run is
    chaotic, and 8 is kept."""
    min_hops: int = 3
    """Candidates nearer than this many edges are already tracked by switching (Sec. 4.7)."""
    switch_hysteresis: float = 0.1
    """A neighbour becomes active when it is nearer than the active place cell by this much (BU)."""
    switch_quality_ratio: float = 0.5
    """A closer neighbour becomes active only if its grid match quality (on the cues its context
    covers) reaches this fraction of the active place cell's: a place cell recorded facing the
    other way cannot track the agent (180 degree field of view)."""
    disconnect_negative: bool = True
    """Disconnect a neighbour whose activity is negative when approached (Sec. 4.7)."""
    activity_window_deg: float | None = None
    """Eq. 1's maximum over head directions, for recognition and disconnection, is taken within
    this half-width of the estimated heading (None: over all head direction cells, Sec. 4.3).
    All place cells share the head direction cells' allocentric frame, so only the heading drift
    has to be searched; with dense contexts (a laser's) Eq. 4 over 360 headings is costly."""

    def __post_init__(self) -> None:
        for name in ("recognition", "disconnect_negative"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"GraphParams.{name} must be a bool")
        if not -1.0 <= self.recognition_threshold <= 1.0:
            raise ParameterError(
                "GraphParams.recognition_threshold must be in [-1, 1], "
                f"got {self.recognition_threshold!r}"
            )
        _non_negative("GraphParams", "confirm_ratio", self.confirm_ratio)
        _non_negative("GraphParams", "confirm_min_quality", self.confirm_min_quality)
        _positive("GraphParams", "overlap_radius", self.overlap_radius)
        if not 0.0 <= self.min_overlap <= 1.0:
            raise ParameterError(
                f"GraphParams.min_overlap must be in [0, 1], got {self.min_overlap!r}"
            )
        _positive("GraphParams", "drift_bound", self.drift_bound)
        if self.activity_window_deg is not None:
            _positive("GraphParams", "activity_window_deg", self.activity_window_deg)
        _non_negative("GraphParams", "drift_per_bu", self.drift_per_bu)
        _non_negative("GraphParams", "switch_hysteresis", self.switch_hysteresis)
        _positive("GraphParams", "support_radius", self.support_radius)
        _non_negative("GraphParams", "switch_quality_ratio", self.switch_quality_ratio)
        if not isinstance(self.max_candidates, int) or self.max_candidates < 1:
            raise ParameterError(
                f"GraphParams.max_candidates must be an int >= 1, got {self.max_candidates!r}"
            )
        if self.recognition_radius is not None:
            _positive("GraphParams", "recognition_radius", self.recognition_radius)
        for shift in self.distinct_shifts:
            _positive("GraphParams", "distinct_shifts", shift)
        if not 0.0 < self.distinct_ratio <= 1.0:
            raise ParameterError(
                f"GraphParams.distinct_ratio must be in (0, 1], got {self.distinct_ratio!r}"
            )
        if not isinstance(self.min_support, int) or self.min_support < 0:
            raise ParameterError(
                f"GraphParams.min_support must be an int >= 0, got {self.min_support!r}"
            )
        steps = self.closure_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ParameterError(
                f"GraphParams.closure_steps must be an int >= 0, got {self.closure_steps!r}"
            )
        steps = self.refine_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ParameterError(
                f"GraphParams.refine_steps must be an int >= 0, got {self.refine_steps!r}"
            )
        _positive("GraphParams", "closure_radius", self.closure_radius)
        _non_negative("GraphParams", "closure_heading_deg", self.closure_heading_deg)
        if not isinstance(self.min_hops, int) or self.min_hops < 1:
            raise ParameterError(f"GraphParams.min_hops must be an int >= 1, got {self.min_hops!r}")


@dataclass(frozen=True)
class RelocalisationParams:
    """Lost and found: when the model decides it is lost, and how it finds its place again.

    The paper's model cannot tell that it is lost (a kidnapped agent goes on linking new place
    cells to the old ones at a wrong offset). Here a step is *surprising* when its grid match
    quality falls below ``surprise_ratio`` times the recent mean quality and below
    ``surprise_quality``: the view no longer fits where the model thinks it is. The map's upkeep
    (context update, switching, recognition, new place cells) is held during a surprising step;
    ``lost_steps`` surprising steps in a row (or ``doubt_steps`` steps of a milder drop) make
    the model lost (``Event.LOST``). It then starts a new place cell from the view, linked to
    nothing, and goes on tracking from it (a fragment of its own, restarted when its own
    tracking fails), while every step searches the rest of the map. Candidates come from the
    place recognition cascade (``PlaceRecognizer``, every head direction), each confirmed by
    the grid match (Eq. 2) at ``confirm_quality`` or better and by distinctness (the match
    must beat itself shifted by ``distinct_shifts``). Each becomes a hypothesis, and up to
    ``max_hypotheses`` are followed at once: each step, the movement the fragment's own
    tracking measured, turned into the hypothesis' frame, predicts the pose there, and the
    grid match must find it (near a neighbouring place cell, the hypothesis moves to it).
    The hypothesis that has held over the most travel becomes the active place cell
    (``Event.RELOCALISED``) once it has held for ``confirm_steps`` steps and ``confirm_travel``
    BU (distance, and turns at ``turn_distance`` BU per radian) and passes the ambiguity test:
    every other live hypothesis at another place (``same_place_radius``, through the graph)
    matches below ``ambiguity_ratio`` of its quality, and so does every place of a wider look
    at the cascade (``twin_factor``). A wrong relocalisation is worse than staying lost: an
    alias that looks like the place from one spot drifts off it as the agent moves, and a
    true twin (a symmetric world) keeps the model lost.

    Measured with the default noise on the bundled scenarios' routes (3 seeds each): the lowest
    ratio of a step's quality to the recent mean was 0.39 (0.13 once, in ``redundant``); the
    first steps after a kidnap in ``loop`` fell to 0.03-0.2 of it.
    """

    __absent_defaults__: ClassVar[dict[str, Any]] = {
        "renew_quality": 0.0, "continuity_quality": None, "with_self_motion": True,
        "hold_ratio": 1.0,
    }
    """What a field is when saved parameters lack it (see ``NavigatorParams``)."""

    enabled: bool = True
    """On (the default; off: the paper's model, never lost, never relocalised). On the bundled
    ``loop`` (``predinav experiment kidnap --runs 5 --kidnaps 10``: 50 kidnaps to free poses
    within 1 BU of the route, one after another, each driving on along the route), 45 were
    noticed and relocalised, all at the right place and within 200 steps (median 58); the 5
    others were never noticed: the view still fitted where the model was (in the three
    traced, put down a few BU back along the corridor driven or in the next one round, the
    quality fell from 0.6-0.7 to 0.25-0.4, above the thresholds of a surprise) and it went on,
    wrong. Driven back to the nearest waypoint instead (``--rejoin nearest``), often along the
    route the other way, it finds no stored view until it turns (35 within 200 steps, measured
    without ``NavigatorParams.renew_turn_deg``). Off until the continuity test
    (``continuity_quality``): without it, in generated worlds the model got lost where a view
    faded (a door, a corner) while its tracking was right, and never came back (25 of the 60
    runs of ``predinav experiment generalise`` had a global estimate on 7-97 % of their steps
    only); under a real rat's path it declared itself lost within the first 250 steps, mostly
    while its local tracking was still right. With the test, under the rat's path
    (``predinav track arena --motion sargolini``, seeds 0-4) it finds its place again after a
    heading slip: mean errors 1.95, 0.26, 0.59, 0.26 and 2.09 BU against 1.83, 2.35, 2.01, 1.27
    and 3.19 off (max 2.1-7.5 BU against 7.1-17.1); the README gives every figure."""
    with_self_motion: bool = False
    """Also when a step is given a self-motion (``Navigator.step(context, motion=...)``). Off by
    default: there the filter's gate already dead-reckons through views that do not fit the
    prediction, and a relocalisation sets the pose outright, against the odometry. Measured with
    the simulated wheels on the 20 generated ``rooms`` worlds of ``predinav experiment fusion
    --kind rooms``: on, the median fused errors fell from 0.466 / 1.103 to 0.304 / 0.760 BU, but
    four worlds went wrong (fused mean errors of 3.1, 4.0, 5.4 and 13.7 BU; ``generate:rooms:2``
    0.80 off, its 13.7 from a relocalisation itself); ``predinav experiment kidnap
    --odometry wheel`` turns it on, as it turns lost and found on."""
    surprise_ratio: float = 0.25
    surprise_quality: float = 0.25
    memory_steps: int = 20
    """Time constant (steps) of the recent mean quality (an exponential mean)."""
    lost_steps: int = 2
    doubt_ratio: float = 0.4
    """The milder drop of ``doubt_steps``: below this fraction of the recent mean quality."""
    doubt_steps: int = 3
    """A milder drop held for longer also makes the model lost: ``doubt_steps`` steps in a row
    below ``surprise_quality`` and below ``doubt_ratio`` times the recent mean (a kidnap to a
    view that half fits the belief). On the bundled scenarios' routes (default noise, and 1
    degree, 2 % noise on ``loop``) such drops lasted 2 steps at most."""
    continuity_quality: float | None = 0.33
    """A step about to make the model lost does so only if the views have broken with the
    views before them: from the first view below ``continuity_ratio`` of the recent mean
    quality, each view is matched in the view of the step before (Eq. 2, around the movement
    predicted since), and the lowest of these qualities must fall below this one. Views that
    went on fitting each other have only left the active place cell's context (a door passed,
    a corner turned): the agent has not been moved, and the upkeep makes a new place cell where
    the last view and this one put it. None: no such test. Measured with refined frames: the
    first view after each of ``loop``'s 50 kidnaps fits the last one before at 0.03-0.27 (45
    kidnaps are found, as without the test); where the views faded while the tracking was
    right, consecutive views fitted each other at 0.42-0.89 in seven generated worlds
    (``rooms`` 0, 1, 3, 6, 8, 16 and ``maze`` 11, the local error 0.01-0.05 BU) and fell to
    0.395 and 0.400 under the animal paths of ``predinav track arena`` (the rat's seed 7, the
    foraging seed 2: at 0.4 both were declared lost for the rest of the run, 81 % and 43 % of
    their steps). The default lies midway between the two."""
    continuity_ratio: float = 0.5
    """Views are matched in the view before from the first whose quality falls below this
    fraction of the recent mean until one is back above it, so that the step a kidnap broke
    with the views before still counts when the drop is only judged a surprise steps later."""
    candidates: int = 4
    """Places the recognition cascade proposes per step while lost: its best outside the lost
    fragments, each tried by the grid match (Eq. 2 over every grid cell)."""
    confirm_quality: float = 0.5
    """Eq. 5 activity per observed cue a candidate's grid match must reach (a good match in the
    bundled scenarios is 0.6-0.8)."""
    confirm_steps: int = 20
    """Steps a candidate place must hold while the agent moves (at the bundled scenarios'
    0.05 BU per step, about one block of travel)."""
    confirm_radius: float = 0.15
    """BU: each step, the grid match in the candidate must lie this near where the fragment's
    own tracking, turned into the candidate's frame, puts the agent (half a grid spacing)."""
    confirm_heading_deg: float = 3.0
    confirm_misses: int = 2
    """Steps in a row a followed place may fail to confirm (its match below
    ``confirm_quality``, and below ``hold_ratio`` of it, or beyond ``confirm_radius`` /
    ``confirm_heading_deg`` of where the fragment's movement puts it) before it is dropped; a
    place is only taken on a step that confirms it, and only confirmed steps count towards
    ``confirm_steps`` and ``confirm_travel``. Off where the fragment puts it, the place is
    followed on from the last pose that fitted, so a jump is never absorbed. One poor view, or
    the lost fragment's own tracking jolting in a turn, is no evidence against a place; an
    alias drifts off and stays off. Measured on ``loop`` (50 kidnaps, each from the explored
    map): 0 dropped places relocalised 34 within 200 steps, 2 gave 39, none wrong either way;
    the places dropped at 0 had held 1-2 BU, by views of quality 0.49-0.50 or 0.15-0.18 BU off
    in a turn. 0: the lost-and-found of before, dropped at the first miss."""
    hold_ratio: float = 0.8
    """A view that fits where a followed place puts it, at a quality below ``confirm_quality``
    but at least this fraction of it, holds the place without evidence: neither a confirmation
    (no count, no travel) nor a miss. Under a real rat's path the views fit less well than on
    the scripted routes (the lost fragment's own tracking at 0.5-0.65), and the right place was
    dropped after three views at 0.46-0.48 in a row, 0.2 BU from the truth. Measured with
    ``predinav experiment kidnap`` (0.8 against 1): ``loop`` 45 of 50 relocalised within 200
    steps either way; ``generate:arena:101`` 11 of 20 against 5, ``generate:maze:101`` 17
    against 16, ``generate:rooms:101`` 17 either way (2 runs of 10 kidnaps), none wrong. 1:
    every view below ``confirm_quality`` is a miss."""
    distinct_shifts: tuple[float, ...] = (1.0, 2.0)
    distinct_ratio: float = 0.9
    confirm_travel: float = 2.0
    """BU a hypothesis must hold over before it is taken: the distance the fragment's own
    tracking says the agent moved, with turns counted at ``turn_distance``. Travel, not steps:
    a standing agent gathers no evidence, and an alias one block off survives a block of
    travel along a straight wall."""
    turn_distance: float = 0.5
    """BU of travel a radian of turning counts for (a turn shows another part of the view)."""
    renew_quality: float = 0.5
    """While lost, the fragment's own tracking makes a new place cell (linked to the active one,
    where the agent is) when its grid match quality falls below this, as
    ``NavigatorParams.renew_quality`` does for the map (the larger of the two applies). A
    kidnapped agent put down facing one way and turning on the spot toward its way on soon
    faces away from what its first fragment place cell stored: tracked on that view alone, the
    fragment's pose jumps, and each jump throws away every place being followed (they must
    move as the fragment does). Measured on ``loop`` (50 kidnaps, rejoining ahead), the first
    fragment place cell's quality fell to 0.2-0.3 in such turns, with jumps of 0.3 BU (the
    largest movement a prediction repeats) every 10-20 steps; renewed, 47 kidnaps of the 50
    relocalised within 200 steps instead of 38 (without ``NavigatorParams.renew_turn_deg``).
    0: only border cells create place cells in the fragment too."""
    max_hypotheses: int = 8
    """Places followed at once while lost (those held over the most travel are kept)."""
    ambiguity_ratio: float = 0.8
    """The ambiguity test: the best hypothesis is taken only when every other live one, at
    another place of the map, matches below this fraction of its quality."""
    max_lost_travel: float | None = 20.0
    """BU of travel since ``Event.LOST`` (the lost fragments' own estimates, across restarts
    of the fragment) beyond which the map is no longer searched (None: always): the
    farther the fragment has gone, the more of what it sees the map has never seen, and a
    place that fits is then more likely a twin than the place itself. In generated ``rooms``
    worlds, every relocalisation found after 450-1400 steps of being lost (23-70 BU) was
    13-28 BU from the truth; after kidnaps in ``loop`` every one came within 300 steps
    (15 BU) and was right."""
    twin_factor: int = 8
    """Before a place is taken, the cascade's ``twin_factor * candidates`` best places are
    checked for another that fits as well (a twin ranked below the per-step candidates), at
    most once every ``confirm_steps`` steps."""
    same_place_radius: float = 0.5
    """BU: two hypotheses in different place cells are the same place when the graph's offset
    between the cells brings their poses this close (and their headings within
    ``confirm_heading_deg``)."""

    def __post_init__(self) -> None:
        for name in ("enabled", "with_self_motion"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"RelocalisationParams.{name} must be a bool")
        for name in (
            "surprise_ratio", "surprise_quality", "confirm_quality", "distinct_ratio",
            "ambiguity_ratio", "doubt_ratio", "renew_quality", "continuity_ratio", "hold_ratio",
        ):  # fmt: skip
            v = getattr(self, name)
            if not (isinstance(v, int | float) and 0.0 <= v <= 1.0):
                raise ParameterError(f"RelocalisationParams.{name} must be in [0, 1], got {v!r}")
        v = self.confirm_misses
        if isinstance(v, bool) or not isinstance(v, int) or v < 0:
            raise ParameterError(
                f"RelocalisationParams.confirm_misses must be an int >= 0, got {v!r}"
            )
        for name in ("memory_steps", "lost_steps", "candidates", "confirm_steps", "max_hypotheses",
                     "doubt_steps", "twin_factor"):  # fmt: skip
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ParameterError(f"RelocalisationParams.{name} must be an int >= 1, got {v!r}")
        _positive("RelocalisationParams", "confirm_radius", self.confirm_radius)
        _positive("RelocalisationParams", "same_place_radius", self.same_place_radius)
        _non_negative("RelocalisationParams", "confirm_travel", self.confirm_travel)
        if self.max_lost_travel is not None:
            _positive("RelocalisationParams", "max_lost_travel", self.max_lost_travel)
        c = self.continuity_quality
        if c is not None and not (isinstance(c, int | float) and 0.0 < c <= 1.0):
            raise ParameterError(
                f"RelocalisationParams.continuity_quality must be in (0, 1] or None, got {c!r}"
            )
        _non_negative("RelocalisationParams", "turn_distance", self.turn_distance)
        _non_negative("RelocalisationParams", "confirm_heading_deg", self.confirm_heading_deg)
        for v in self.distinct_shifts:
            _positive("RelocalisationParams", "distinct_shifts", v)


Backend = Literal["scipy", "gtsam"]
"""Which solver relaxes the graph: SciPy's sparse least squares, or GTSAM's iSAM2."""

Method = Literal["gauss-newton", "trf"]
"""The SciPy back end's algorithm: damped Gauss-Newton on the normal equations, or SciPy's
trust-region reflective ``least_squares``."""

GateStatistic = Literal["normalised", "weighted"]
"""What the gate tests: the residual normalised by its own covariance, or by the edge's
information only (see the module docstring)."""


@dataclass(frozen=True)
class RelaxParams:
    """How a pose graph is relaxed and gated."""

    backend: Backend = "scipy"
    """``"scipy"`` (default) or ``"gtsam"`` (needs the ``posegraph`` extra)."""
    method: Method = "gauss-newton"
    """The SciPy back end's algorithm (ignored by GTSAM)."""
    max_iterations: int = 100
    """Iterations per relaxation (GTSAM: iSAM2 updates). A warm start after one new closure
    converges in a few; a limit of 1-3 gives a cheap partial relaxation."""
    tolerance: float = 1e-12
    """Stop when an iteration lowers the cost by less than this fraction of it (SciPy), or when no
    pose moves by more than this many length units or radians (GTSAM)."""
    gtsam_relinearize_threshold: float = 1e-4
    """iSAM2 relinearises a variable whose update exceeds this (length units and radians)."""
    gate_probability: float | None = 0.999
    """The chi-square quantile a loop closure's statistic must stay below, or None for no gate.
    0.999: a closure consistent with the map is rejected once in a thousand tests."""
    gate_statistic: GateStatistic = "normalised"
    """The statistic the gate tests (see the module docstring)."""

    def __post_init__(self) -> None:
        if self.backend not in ("scipy", "gtsam"):
            raise ParameterError(
                f"RelaxParams.backend must be 'scipy' or 'gtsam', got {self.backend!r}"
            )
        if self.method not in ("gauss-newton", "trf"):
            raise ParameterError(
                f"RelaxParams.method must be 'gauss-newton' or 'trf', got {self.method!r}"
            )
        if not isinstance(self.max_iterations, int) or self.max_iterations < 1:
            raise ParameterError(
                f"RelaxParams.max_iterations must be an int >= 1, got {self.max_iterations!r}"
            )
        for name in ("tolerance", "gtsam_relinearize_threshold"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"RelaxParams.{name} must be a finite number >= 0, got {v!r}")
        p = self.gate_probability
        if p is not None and not (isinstance(p, int | float) and 0.0 < p < 1.0):
            raise ParameterError(
                f"RelaxParams.gate_probability must be in (0, 1) or None, got {p!r}"
            )
        if self.gate_statistic not in ("normalised", "weighted"):
            raise ParameterError(
                f"RelaxParams.gate_statistic must be 'normalised' or "
                f"'weighted', got {self.gate_statistic!r}"
            )


@dataclass(frozen=True)
class MapRelaxationParams:
    """A map that corrects itself (``model.map_relaxation``): every place cell gets a pose (x, y,
    heading) in the first place cell's frame, kept by an SE(2) pose graph of the navigation
    graph's links, relaxed at each loop closure; a closure the chi-square gate rejects is
    unlinked. Links then carry the rotation a recognition measures between two place cells'
    frames (the paper's model takes every frame as aligned with the head direction cells).

    The uncertainty of a link comes from the grid match that made it (quality q, Eq. 5 activity
    per observed cue, floored at ``min_quality``): independent errors of standard deviation
    ``sigma_xy * spacing / q`` on x and y (``spacing``: the primary module's) and
    ``sigma_heading_cells * (360 / n_cells) / q`` degrees on the rotation (a head direction
    cell's width). A creation link's translation is a lattice position and its rotation is 0,
    but the pose the agent reached there was tracked through the place cell, so the same rule
    weighs it by the match at creation. With self-motion (``FusionParams``) the filter knows
    how uncertain the pose is that the link is measured from, and its covariance is added to
    the rule's: a link measured from a pose the view has corrected little (after views the
    gate refused) is weighed by the uncertainty that pose still has, not as one match. Only
    the ratios matter for where the poses relax to; the absolute values set how far a closure
    may disagree with the map before the gate (whose probability is
    ``relax.gate_probability``) rejects it. The defaults follow the creation links' errors
    measured against the simulator's truth on ``loop`` (0.02-0.05 BU per link at qualities
    around 0.6, seeds 0-2) and the rotations recognitions measured there (0.6-4 degrees after
    54 links).
    """

    enabled: bool = False
    """Off: the paper's model (aligned frames, positions summed along the graph, no gate). On:
    relaxed poses for the global estimate, Eq. 3 and the recognition gate."""
    relax: RelaxParams = field(default_factory=RelaxParams)
    """Back end (SciPy or GTSAM), iterations and the gate."""
    sigma_xy: float = 0.1
    """Standard deviation of a link's x and y at match quality 1, in grid spacings."""
    sigma_heading_cells: float = 0.5
    """Standard deviation of a link's rotation at match quality 1, in head direction cells."""
    min_quality: float = 0.1
    """Match qualities below this count as this (a link is never weightless)."""

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ParameterError("MapRelaxationParams.enabled must be a bool")
        if not isinstance(self.relax, RelaxParams):
            raise ParameterError("MapRelaxationParams.relax must be a RelaxParams")
        _positive("MapRelaxationParams", "sigma_xy", self.sigma_xy)
        _positive("MapRelaxationParams", "sigma_heading_cells", self.sigma_heading_cells)
        if not (isinstance(self.min_quality, int | float) and 0.0 < self.min_quality <= 1.0):
            raise ParameterError(
                f"MapRelaxationParams.min_quality must be in (0, 1], got {self.min_quality!r}"
            )


@dataclass(frozen=True)
class FusionParams:
    """Self-motion fused with vision (``Navigator.step(context, motion=...)``): the movement an
    odometer or a gyro measured becomes the prediction, and the grid match corrects it.

    The rule is an extended Kalman filter (Thrun, Burgard and Fox, *Probabilistic Robotics*,
    2005, ch. 3 and 7) on the pose (x, y, heading) in the active place cell's frame and on two
    states of the sensor: the odometer's scale error (the measured translation is ``1 + scale``
    times the true one) and, optionally, the gyro's bias (rad per step, subtracted from each
    measured turn). The prediction carries the motion's covariance, the grid match (Eq. 2,
    searched around the prediction) is the measurement, and each is weighted by the other's
    uncertainty; the view also calibrates the odometer, so that in the dark the dead reckoning
    drifts less than the raw odometry. The match's uncertainty follows the rule of
    ``MapRelaxationParams``: independent errors of ``sigma_xy * spacing / q`` on x and y and
    ``sigma_heading_cells * (360 / n_cells) / q`` degrees on the heading, q the match quality
    floored at ``min_quality``. They come from the step-to-step jitter of the matches measured
    against the simulator's truth (0.014 BU and 0.23 degrees at q = 0.66 on ``loop``, the same
    in two generated worlds): x and y three times it, since a place cell's context has errors
    of its own, shared by every match in it, which the jitter does not show; the heading the
    jitter itself (see ``sigma_heading_cells``). Without a motion (``motion=None``) none of
    this is used: the paper's prediction and filter.
    """

    sigma_xy: float = 0.1
    """Standard deviation of the match's x and y at quality 1, in grid spacings."""
    sigma_heading_cells: float = 0.15
    """Standard deviation of the match's heading at quality 1, in head direction cells: the
    measured jitter (0.23 degrees at q = 0.66). A heading error a place cell's context shares
    with all its matches lies in the place cell's frame, which no match can correct; a larger
    deviation only slows the view's correction of the gyro's error on a turn, and a place cell
    made during the turn keeps that error (on ``loop`` seed 0 with the wheels: 0.8 degrees,
    passed on to the place cells after it for some 900 steps). Measured with the simulated
    wheels against 0.5: on ``loop`` (seeds 0-4) fused mean / max 0.153 / 0.484 BU against
    0.214 / 0.624 (vision alone 0.175 / 0.541), in eight generated ``rooms`` worlds a median
    mean error of 0.71 BU against 0.99 (vision alone 2.13); 0.2 and 0.3 lay between. At 1
    degree / 2 % vision noise (``loop``, seeds 0-9), where the jitter is larger, the two were
    alike: 0.274 / 1.085 against 0.271 / 1.184 (vision alone 1.081 / 4.223; vision alone is
    0.209 / 0.544 and 0.542 / 1.838 with refined frames, which are off with self-motion)."""
    min_quality: float = 0.1
    """Match qualities below this count as this."""
    sigma_velocity: float = 0.02
    """Standard deviation per step (BU, each axis) of the movement the model repeats when the
    motion measures the turn only (a gyro): the translation is then the model's last movement,
    turned with the agent."""
    bias_prior_deg: float = 0.0
    """Prior standard deviation of the gyro's bias, degrees per step (0: the bias is not
    estimated). Off by default: a view's heading errors persist over the steps spent in one
    place cell, and the filter, which takes them as independent, then reads them as a bias and
    integrates it. Measured with the simulated wheel odometry on ``loop`` (seeds 0-4) and eight
    generated worlds: fused beat vision only and dead reckoning on 5 of 13 runs with the bias
    estimated (0.2 degrees per step, walk 0.002), on 11 of 13 without."""
    bias_walk_deg: float = 0.0
    """Standard deviation of the bias's change per step (a random walk), degrees per step."""
    scale_prior: float = 0.05
    """Prior standard deviation of the odometer's scale error (0.05: 5 %)."""
    scale_walk: float = 1e-4
    """Standard deviation of the scale error's change per step (a random walk)."""
    gate_probability: float | None = 0.999
    """A match whose disagreement with the prediction is beyond this quantile of the chi-square
    distribution (3 degrees of freedom, the innovation's Mahalanobis distance) is not fused:
    the model dead-reckons on. None: every match is fused. Only a motion that measures the
    translation gates the view: with a gyro alone, the translation repeated from the model's
    own movement drifts faster than its deviation grows, and the gate would never let the view
    back in."""
    noise_evidence: float | None = 3.0
    """Sensor noise measured from the data (covariance matching: Mehra, IEEE Trans. Autom.
    Control 17, 1972; Myers and Tapley, ibid. 21, 1976). Within one place cell, the difference d
    of two consecutive matches less the measured movement between them is v_k - v_(k-1) - w_k
    (v the view's error, w the motion's), so the lag-one covariance of d is -var(v) and its
    variance 2 var(v) + var(w): from them, for the position and for the heading, the ratio of
    the true to the declared variance of the view and of the motion. A ratio is used, scaling
    the declared covariance, once it lies more than this many (approximate) standard errors from
    1; None: the declared deviations throughout. The view's rule is only ever raised: it also
    covers the error a place cell's context shares with all its matches, which differences do
    not see. Measured: with the simulator's wheels, whose deviations are declared as drawn, no
    ratio passed the test on ``loop`` (seeds 0-4: figures unchanged) nor in 17 of 20 generated
    ``rooms`` worlds (medians unchanged); with a gyro alone the repeated movement's
    ``sigma_velocity`` was found 3 to 7 times too large (in variance) and lowered. On the
    Killian log, whose odometry is declared at 0.81 degrees per scan (its edges are off by 0.12
    against the reference), the scans' heading variance was raised 6.8-fold and the odometry's
    lowered to 0.05 of the declared (the README gives the figures)."""
    noise_min_steps: int = 50
    """Pairs of consecutive differences measured before any ratio is tested."""

    def __post_init__(self) -> None:
        for name in ("sigma_xy", "sigma_heading_cells", "sigma_velocity"):
            _positive("FusionParams", name, getattr(self, name))
        for name in ("bias_prior_deg", "bias_walk_deg", "scale_prior", "scale_walk"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise ParameterError(f"FusionParams.{name} must be a finite number >= 0, got {v!r}")
        if not (isinstance(self.min_quality, int | float) and 0.0 < self.min_quality <= 1.0):
            raise ParameterError(
                f"FusionParams.min_quality must be in (0, 1], got {self.min_quality!r}"
            )
        p = self.gate_probability
        if p is not None and not (isinstance(p, int | float) and 0.0 < p < 1.0):
            raise ParameterError(
                f"FusionParams.gate_probability must be in (0, 1) or None, got {p!r}"
            )
        z = self.noise_evidence
        if z is not None and not (isinstance(z, int | float) and math.isfinite(z) and z > 0):
            raise ParameterError(
                f"FusionParams.noise_evidence must be a finite number > 0 or None, got {z!r}"
            )
        m = self.noise_min_steps
        if not isinstance(m, int) or isinstance(m, bool) or m < 2:
            raise ParameterError(f"FusionParams.noise_min_steps must be an int >= 2, got {m!r}")


@renamed_fields(match_max_distance="max_match_distance")
@dataclass(frozen=True)
class NavigatorParams:
    """Everything the Navigator needs; ``grid_modules`` is a tuple so several modules can exist
    (Sec. 6's future work); the one with the smallest spacing drives border events (Sec. 4.5)."""

    __absent_defaults__: ClassVar[dict[str, Any]] = {"renew_turn_deg": None}
    """What a field is when saved parameters lack it (``store.params_json``): they were saved
    before it existed, by a model that did not have it."""

    head_direction: HeadDirectionParams = field(default_factory=HeadDirectionParams)
    place_cell: PlaceCellParams = field(default_factory=PlaceCellParams)
    grid_modules: tuple[GridModuleParams, ...] = (GridModuleParams(),)
    graph: GraphParams = field(default_factory=GraphParams)
    relocalisation: RelocalisationParams = field(default_factory=RelocalisationParams)
    relaxation: MapRelaxationParams = field(default_factory=MapRelaxationParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    """How a self-motion measurement, when the step is given one, is fused with the view."""
    extrapolate: bool = True
    """Predict the next pose by repeating the last estimated movement (path integration from the
    model's own estimates; ``docs/interpretation.md``, "Predictive tracking"). Off: predict no
    movement."""

    motion_model: Literal["velocity", "forward"] = "velocity"
    """How the prediction extrapolates: "velocity" repeats the last estimated movement (a vector
    in the allocentric frame); "forward" repeats the last forward speed along the predicted
    heading, never backwards: a robot or a walker moves where it faces, and along a corridor,
    where the view leaves the movement undetermined, a small backward error would otherwise be
    repeated and grow."""
    smoothing: tuple[float, float] = (1.0, 1.0)
    """(alpha, beta) of an alpha-beta filter of the pose around the prediction: alpha = 1 takes
    each step's measurement as it is (Eq. 2); beta = 1 takes the last movement as the velocity."""
    max_cue_distance: float | None = None
    """Cues farther than this (BU) are not used (None: all). Depth precision falls with distance
    (tanh depth, Sec. 5.1), so the farthest cues carry the largest errors."""
    max_match_distance: float | None = None
    """Cues farther than this (BU) are stored in new place cells but not matched (None: all are
    matched). A stored context that reaches farther than the matched one leaves no truncation
    bias: matched cues then find their partners wherever the agent has moved within the module,
    whereas with equal ranges the far end of a corridor wall matches best at no movement."""
    renew_quality: float = 0.0
    """A new place cell is also created, where the agent is, when the grid match quality falls
    below this (0: never, the paper's model: only border cells create place cells, Sec. 4.5).
    A real robot turns on the spot: with a 180 degree field of view the view then leaves what
    the active place cell stored long before a border cell is reached."""
    renew_turn_deg: float | None = 60.0
    """A new place cell is also created, where the agent is, once its heading has turned by
    more than this (degrees) from the heading the active place cell recorded its context at
    (``PlaceCell.heading``; not known, as in a map of an older predinav: from the heading at
    its first step since it became active). None: never, the paper's model, where only border
    cells create place cells (Sec. 4.5). With a 180 degree field of view a turn of 60 degrees
    leaves two thirds of what the place cell saw in view: the new place cell is made while the
    view still fits, where the agent is, and linked as at a border. A rat or a robot turning
    on the spot otherwise faces, long before a border cell, a view its place cell never saw,
    and tracking it there fails (``renew_quality`` waits for the match to fade, at a level
    that depends on the noise).

    Measured with the default noise, against None, both without refined frames
    (``GraphParams.refine_steps`` 0): on ``loop`` (seeds 0-4) mean / max error
    0.175 / 0.541 BU against 0.215 / 1.278, every loop closed, closure errors 0.08-0.51 BU
    (0.11-1.28); in 60 generated worlds (``predinav experiment generalise --kind all``, seeds
    0-19) median mean errors 2.08 / 2.27 / 0.30 BU in rooms / mazes / arenas against 7.72 /
    6.13 / 1.13 (lower in 54 of the 60), worst max 19.6 BU against 56.4, 34 wrong closures of
    613 against 32 of 200; under the real rat's path (``predinav track arena --motion
    sargolini``) mean / max 0.871 / 7.83 BU, 7 wrong recognitions of 214, against 9.1 / 16.4
    BU, 11 of 24; under RatInABox's foraging (seeds 0-4) 0.19-2.82 BU against 2.7-16.2. At 1
    degree / 2 % noise on ``loop`` (10 seeds) 1.08 / 4.22 BU, 3 loops closed, none wrong,
    against 0.96 / 3.73 BU, 2 closed, 1 wrong. With all-round contexts on, a place cell taught
    its other sides is still renewed when faced more than this far from where it was
    recorded."""
    max_speed: float | None = None
    """Largest movement per step the prediction repeats (BU; None: the primary module's spacing).
    A larger estimated movement is taken for a jump and scaled down."""

    def __post_init__(self) -> None:
        if self.motion_model not in ("velocity", "forward"):
            raise ParameterError(
                "NavigatorParams.motion_model must be 'velocity' or 'forward', "
                f"got {self.motion_model!r}"
            )
        t = self.renew_turn_deg
        if t is not None and not (
            isinstance(t, int | float) and not isinstance(t, bool) and 0.0 < t < 180.0
        ):
            raise ParameterError(
                f"NavigatorParams.renew_turn_deg must be in (0, 180) degrees or None, got {t!r}"
            )
        if not 0.0 <= self.renew_quality <= 1.0:
            raise ParameterError(
                f"NavigatorParams.renew_quality must be in [0, 1], got {self.renew_quality!r}"
            )
        if len(self.smoothing) != 2 or not all(0.0 < v <= 1.0 for v in self.smoothing):
            raise ParameterError(
                f"NavigatorParams.smoothing must be (alpha, beta) in (0, 1], got {self.smoothing!r}"
            )
        for name in ("max_cue_distance", "max_match_distance", "max_speed"):
            if getattr(self, name) is not None:
                _positive("NavigatorParams", name, getattr(self, name))
        if not isinstance(self.grid_modules, tuple) or not self.grid_modules:
            raise ParameterError("NavigatorParams.grid_modules must be a non-empty tuple")
        for m in self.grid_modules:
            if not isinstance(m, GridModuleParams):
                raise ParameterError("NavigatorParams.grid_modules items must be GridModuleParams")
        checks = (
            ("head_direction", HeadDirectionParams),
            ("place_cell", PlaceCellParams),
            ("graph", GraphParams),
            ("relocalisation", RelocalisationParams),
            ("relaxation", MapRelaxationParams),
            ("fusion", FusionParams),
        )
        for name, cls in checks:
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"NavigatorParams.{name} must be a {cls.__name__}")

    @classmethod
    def paper(cls) -> NavigatorParams:
        """The model as published (Gay et al. 2021): place cells made at border cells only (no
        renewal after a turn), one tracking window on every step searched by the pure argmax
        (no heading prior), no relaxed map, no all-round contexts, no relocalisation, and
        recognition confirmed at the border event by the grid match alone (no distinctness
        test, no waiting closure), whatever the defaults are."""
        return cls(
            renew_turn_deg=None,
            grid_modules=(GridModuleParams(steady_radius=None, heading_weight=0.0),),
            place_cell=PlaceCellParams(all_round=False),
            graph=GraphParams(distinct_shifts=(), closure_steps=0, min_support=0, refine_steps=0),
            relocalisation=RelocalisationParams(enabled=False),
            relaxation=MapRelaxationParams(enabled=False),
        )

    @property
    def primary_module(self) -> int:
        """Index of the module with the smallest spacing: it defines border events (Sec. 4.5)."""
        return min(range(len(self.grid_modules)), key=lambda i: self.grid_modules[i].spacing)

    def to_dict(self) -> dict:
        """A JSON-ready description, for the experiments' records."""
        from dataclasses import asdict

        return asdict(self)
