"""Range scans of a real 2-D laser scanner, and the depth model of such a sensor.

A :class:`RangeScan` is what a planar scanner reports once per sweep: beam bearings (rad,
counter-clockwise from straight ahead, the egocentric frame of :mod:`predinav.context`) and the
range along each beam. The paper's simulated eye (180 degrees at 1 degree, Sec. 5.1) has exactly
the geometry of the common scanners (SICK LMS 200 on the MIT Killian Court robot).

Unlike the simulated eye (tanh depth, quantised, Sec. 5.1 and ``docs/interpretation.md``), a laser
measures metric range with a roughly constant noise: :class:`RangeSensorModel` is that model
(Gaussian range noise with an absolute and a relative part, a maximum range beyond which a beam
reports no hit). Lengths are in the unit of the data (metres for real logs); nothing here assumes
a unit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from predinav.errors import PredinavError


class ScanError(PredinavError, ValueError):
    """A range scan or its sensor model is malformed."""


@dataclass(frozen=True, eq=False)
class RangeScan:
    """One sweep of a planar range scanner.

    ``angles`` (N,) beam bearings in rad, counter-clockwise from straight ahead, finite and
    strictly monotonic; ``ranges`` (N,) distances along the beams. A beam has a hit when its
    range is finite and ``min_range < range < max_range``: scanners report "no return" as
    max-range, 0, inf or NaN readings, and all of those become no hit. ``intensities`` (N,) are
    optional (remission values); ``timestamp`` in seconds.
    """

    angles: np.ndarray
    ranges: np.ndarray
    max_range: float
    timestamp: float = 0.0
    intensities: np.ndarray | None = None
    min_range: float = 0.0

    def __post_init__(self) -> None:
        angles = np.asarray(self.angles, dtype=np.float64)
        ranges = np.asarray(self.ranges, dtype=np.float64)
        if angles.ndim != 1 or ranges.ndim != 1:
            raise ScanError(f"angles {angles.shape} and ranges {ranges.shape} must be 1-D")
        if angles.shape != ranges.shape:
            raise ScanError(f"{angles.size} beam angles but {ranges.size} ranges: they must match")
        if not np.all(np.isfinite(angles)):
            raise ScanError("beam angles must be finite")
        if angles.size > 1:
            step = np.diff(angles)
            if not (np.all(step > 0) or np.all(step < 0)):
                raise ScanError("beam angles must be strictly increasing or strictly decreasing")
        if not (math.isfinite(self.max_range) and self.max_range > 0):
            raise ScanError(f"max_range must be finite and > 0, got {self.max_range!r}")
        if not (math.isfinite(self.min_range) and 0 <= self.min_range < self.max_range):
            raise ScanError(f"min_range must be in [0, max_range), got {self.min_range!r}")
        if not math.isfinite(self.timestamp):
            raise ScanError(f"timestamp must be finite, got {self.timestamp!r}")
        if np.any(ranges[np.isfinite(ranges)] < 0):
            raise ScanError("ranges must not be negative")
        intensities = None
        if self.intensities is not None:
            intensities = np.asarray(self.intensities, dtype=np.float64)
            if intensities.size == 0:
                intensities = None
            elif intensities.shape != ranges.shape:
                raise ScanError(
                    f"{intensities.size} intensities for {ranges.size} beams: they must match"
                )
        for name, arr in (("angles", angles), ("ranges", ranges), ("intensities", intensities)):
            if arr is not None:
                arr = np.ascontiguousarray(arr)
                arr.flags.writeable = False
                object.__setattr__(self, name, arr)
        object.__setattr__(self, "max_range", float(self.max_range))
        object.__setattr__(self, "min_range", float(self.min_range))
        object.__setattr__(self, "timestamp", float(self.timestamp))

    @classmethod
    def from_sweep(cls, start: float, increment: float, ranges: np.ndarray, max_range: float,
                   **kwargs: object) -> RangeScan:
        """A scan whose beam i has the bearing ``start + i * increment`` (the ROS / CARMEN way)."""
        ranges = np.asarray(ranges, dtype=np.float64)
        return cls(start + increment * np.arange(ranges.size), ranges, max_range, **kwargs)

    def __len__(self) -> int:
        return int(self.ranges.shape[0])

    @property
    def hit(self) -> np.ndarray:
        """Mask (N,) of the beams that hit something."""
        r = self.ranges
        with np.errstate(invalid="ignore"):
            return np.isfinite(r) & (r > self.min_range) & (r < self.max_range)

    def points(self) -> np.ndarray:
        """Egocentric positions (M, 2) of the hits (x forward, y left)."""
        h = self.hit
        a, r = self.angles[h], self.ranges[h]
        return np.column_stack([r * np.cos(a), r * np.sin(a)])


@dataclass(frozen=True)
class RangeSensorModel:
    """The depth model of a laser range finder (replaces the simulated eye's tanh, Sec. 5.1).

    A beam that hits a surface at true distance d reports ``d + N(0, sigma(d))`` with
    ``sigma(d) = range_sigma + range_sigma_rel * d``; beyond ``max_range`` (or below
    ``min_range``) it reports no hit (``max_range`` itself, the CARMEN / SICK convention). Defaults
    are those of a SICK LMS 200 in cm mode (about 1 cm: the datasheet's +-15 mm systematic and
    5 mm statistical errors) and the 50 m maximum range logged at Killian Court (the
    ``max_range`` of its ROBOTLASER1 lines). Lengths in the data's unit (metres).
    """

    max_range: float = 50.0
    min_range: float = 0.0
    range_sigma: float = 0.01
    range_sigma_rel: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_range) and self.max_range > 0):
            raise ScanError(f"RangeSensorModel.max_range must be > 0, got {self.max_range!r}")
        if not (0 <= self.min_range < self.max_range):
            raise ScanError(f"RangeSensorModel.min_range must be in [0, max_range), got "
                            f"{self.min_range!r}")
        if not (self.range_sigma >= 0 and math.isfinite(self.range_sigma)):
            raise ScanError(f"RangeSensorModel.range_sigma must be >= 0, got {self.range_sigma!r}")
        if not (self.range_sigma_rel >= 0 and math.isfinite(self.range_sigma_rel)):
            raise ScanError(
                f"RangeSensorModel.range_sigma_rel must be >= 0, got {self.range_sigma_rel!r}"
            )

    def sigma(self, distance: np.ndarray) -> np.ndarray:
        """Standard deviation of the range noise at true distances ``distance``."""
        return self.range_sigma + self.range_sigma_rel * np.asarray(distance, dtype=np.float64)

    def measure(self, angles: np.ndarray, true_ranges: np.ndarray, rng: np.random.Generator,
                timestamp: float = 0.0) -> RangeScan:
        """The scan this sensor reports for true distances ``true_ranges`` (inf: nothing there).

        Noise comes from ``rng``; beams whose true distance is outside (min_range, max_range)
        report ``max_range`` (no hit), and a noisy reading is clipped into [0, max_range].
        """
        d = np.asarray(true_ranges, dtype=np.float64)
        out = np.full(d.shape, self.max_range)
        seen = np.isfinite(d) & (d > self.min_range) & (d < self.max_range)
        noisy = d[seen] + rng.normal(0.0, 1.0, int(seen.sum())) * self.sigma(d[seen])
        out[seen] = np.clip(noisy, 0.0, self.max_range)
        return RangeScan(angles, out, self.max_range, timestamp, min_range=self.min_range)


@dataclass(frozen=True)
class ScanContextParams:
    """How a range scan becomes a context: corners, occluding edges and sampled hits.

    As in the simulator (``docs/interpretation.md``, "Cue types": cues are objects, not rays,
    since per-ray cues slide along walls), a scan gives punctual cues at the corners of its
    geometry (INNER_CORNER, OUTER_CORNER), at the near side of depth jumps (OUTER_CORNER) and
    HIT cues subsampled along the surfaces. Lengths in the data's unit (metres for Killian Court).

    ``detector``: "perception" (default) is the simulator's own detector for range data,
    :func:`predinav.perception.detect_geometric_cues` (adaptive breakpoints, Douglas-Peucker
    pieces, corners at the intersection of fitted lines: the same cues as in the simulator);
    "segments" is the vectorised detector of :mod:`predinav.sensors.adapter` (corners from the
    turn of the surface over a window), several times faster.

    Both: ``max_cue_range`` (hits farther are ignored: far beams of a real scanner graze
    surfaces), ``corner_angle_deg`` (the turn that makes a corner), ``min_segment_points``
    (surfaces with fewer hits are dropped: clutter, people's legs), ``sensor`` (its range noise
    sets the breakpoint margin).
    "perception" only: ``breakpoint_angle_deg``, ``split_tolerance``, ``hit_stride`` (one HIT
    every that many beams), ``miss_is_edge`` (see :class:`predinav.perception.CueParams`).
    "segments" only: ``hit_spacing`` (arc length between HIT cues, 0: none), ``break_distance``
    (neighbouring hits farther apart are on different surfaces), ``corner_window`` (surface
    length on each side to measure a turn), ``corner_min_separation`` (of two corners closer
    than this the sharper is kept), ``anchored_hits`` (sample HITs from corners and occluding
    edges, and only on pieces of surface that have one; False, the default: from each
    surface's first beam, which makes them slide with the sensor, but on Killian Court the
    anchored samples are too few: scan-to-scan matching errors, 90th percentile, 0.8 m anchored
    against 0.25 m not), ``interpolate_hits`` (sample HITs evenly along each surface's
    polyline, interpolating between its beams, rather than taking the first beam of each
    ``hit_spacing`` of arc length: the beams of a far or oblique surface are farther apart than
    alpha', and matching sampled beams then favours the place cell's own viewpoint),
    ``bridge_gap`` (0: off; gaps between neighbouring hits, missed beams included, up to this
    long do not break a surface when the polyline runs straight across them, within
    ``bridge_angle_deg`` on both sides: the sparse beams of a wall seen at grazing incidence
    then stay one surface), ``grazing_angle_deg`` (the near end of a depth jump
    is an occluding edge only when its surface meets the beam at more than this angle and the far
    point does not continue that surface: corridor walls seen at grazing incidence break into
    sparse points whose ends move with the sensor).
    """

    detector: Literal["perception", "segments"] = "perception"
    max_cue_range: float = 20.0
    corner_angle_deg: float = 45.0
    min_segment_points: int = 3
    sensor: RangeSensorModel = field(default_factory=RangeSensorModel)
    breakpoint_angle_deg: float = 10.0
    split_tolerance: float = 0.05
    hit_stride: int = 5
    miss_is_edge: bool = False
    hit_spacing: float = 0.5
    break_distance: float = 0.5
    corner_window: float = 0.4
    corner_min_separation: float = 0.4
    anchored_hits: bool = False
    interpolate_hits: bool = False
    bridge_gap: float = 0.0
    bridge_angle_deg: float = 5.0
    grazing_angle_deg: float = 20.0

    def __post_init__(self) -> None:
        if self.detector not in ("perception", "segments"):
            raise ScanError(
                f"ScanContextParams.detector must be 'perception' or 'segments', got "
                f"{self.detector!r}"
            )
        for name in ("max_cue_range", "break_distance", "corner_window", "split_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ScanError(f"ScanContextParams.{name} must be > 0, got {value!r}")
        for name in ("hit_spacing", "corner_min_separation", "bridge_gap"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ScanError(f"ScanContextParams.{name} must be >= 0, got {value!r}")
        if not (0 < self.bridge_angle_deg < 90):
            raise ScanError(
                f"ScanContextParams.bridge_angle_deg must be in (0, 90), got "
                f"{self.bridge_angle_deg!r}"
            )
        if not (0 <= self.grazing_angle_deg < 90):
            raise ScanError(
                f"ScanContextParams.grazing_angle_deg must be in [0, 90), got "
                f"{self.grazing_angle_deg!r}"
            )
        if not (0 < self.corner_angle_deg < 180):
            raise ScanError(
                f"ScanContextParams.corner_angle_deg must be in (0, 180), got "
                f"{self.corner_angle_deg!r}"
            )
        if not (0 < self.breakpoint_angle_deg < 90):
            raise ScanError(
                f"ScanContextParams.breakpoint_angle_deg must be in (0, 90), got "
                f"{self.breakpoint_angle_deg!r}"
            )
        if self.min_segment_points < 1 or self.hit_stride < 1:
            raise ScanError("ScanContextParams.min_segment_points and hit_stride must be >= 1")

    @property
    def cue_params(self):  # -> predinav.perception.CueParams (imported lazily: numba)
        """The perception detector's parameters derived from these (never stored twice)."""
        from predinav.perception import CueParams

        return CueParams(
            max_range=self.max_cue_range,
            breakpoint_angle_deg=self.breakpoint_angle_deg,
            range_sigma=self.sensor.range_sigma,
            split_tolerance=self.split_tolerance,
            corner_min_angle_deg=self.corner_angle_deg,
            min_run_points=self.min_segment_points,
            hit_stride=self.hit_stride,
            miss_is_edge=self.miss_is_edge,
        )
