"""A range scan becomes a :class:`~predinav.context.Context`: corners and sampled hits.

:func:`scan_to_context` uses the simulator's detector for range data
(:func:`predinav.perception.detect_geometric_cues`) by default, or the vectorised detector of this
module, :func:`geometric_cues` (``ScanContextParams.detector = "segments"``), described here.

The scan's hits within ``max_cue_range`` are split into surfaces (runs of neighbouring beams whose
points are close); each surface gives

- INNER_CORNER / OUTER_CORNER cues where its direction turns by more than ``corner_angle_deg``
  over ``corner_window`` on each side (a left turn, scanning counter-clockwise, is re-entrant), and
  OUTER_CORNER cues at the near end of a depth jump (an occluding edge: door frames, pillars);
- HIT cues, one every ``hit_spacing`` of arc length (the no-colour cue type of real scanners).

The ranges are metric (the real sensor's depth model,
:class:`~predinav.sensors.scan.RangeSensorModel`), not the simulated eye's tanh. Lengths are in
the unit of the data.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from predinav.context import Context, CueType
from predinav.sensors.scan import RangeScan, ScanContextParams


def scan_to_context(scan: RangeScan, params: ScanContextParams | None = None) -> Context:
    """The context (egocentric cues) of one range scan; an empty context when nothing is seen.

    Beams without a hit (see :attr:`RangeScan.hit`) are misses; the detector is chosen by
    ``params.detector`` (the simulator's own range-data detector by default).
    """
    params = params or ScanContextParams()
    if params.detector == "segments":
        return geometric_cues(scan, params)
    from predinav.perception import detect_geometric_cues

    angles, ranges = scan.angles, np.where(scan.hit, scan.ranges, np.inf)
    if angles.size > 1 and angles[1] < angles[0]:  # the detector wants counter-clockwise order
        angles, ranges = angles[::-1], ranges[::-1]
    return detect_geometric_cues(angles, ranges, None, params.cue_params)


def _separated(pts: np.ndarray, order: np.ndarray, separation: float) -> np.ndarray:
    """Greedy suppression: the points of ``order`` (best first) kept when farther than
    ``separation`` from every point kept before them."""
    return _separated_kernel(np.ascontiguousarray(pts[:, 0]), np.ascontiguousarray(pts[:, 1]),
                             np.asarray(order, np.int64), float(separation) ** 2)


@nb.njit(cache=True)
def _separated_kernel(x, y, order, sep2):  # pragma: no cover
    kept = np.empty(order.shape[0], np.int64)
    m = 0
    for k in order:
        ok = True
        for j in range(m):
            dx = x[k] - x[kept[j]]
            dy = y[k] - y[kept[j]]
            if dx * dx + dy * dy <= sep2:
                ok = False
                break
        if ok:
            kept[m] = k
            m += 1
    return kept[:m]


def _collinear_gaps(pts: np.ndarray, gap: np.ndarray, params: ScanContextParams) -> np.ndarray:
    """Gaps (n-1,) up to ``bridge_gap`` long that continue the polyline straight on both sides:
    the sparse beams of a wall seen at grazing incidence, one surface rather than many."""
    d = np.diff(pts, axis=0)
    u = d / np.maximum(gap, 1e-12)[:, None]  # (n-1, 2) unit directions of the gaps
    cos_max = np.cos(np.radians(params.bridge_angle_deg))
    cos_prev = np.sum(u[1:] * u[:-1], axis=1)  # between gap k-1 and gap k, for k >= 1
    ok_prev = np.concatenate([[False], cos_prev >= cos_max])
    ok_next = np.concatenate([cos_prev >= cos_max, [False]])
    straight = ok_prev & ok_next
    return straight & (gap <= params.bridge_gap)


def _segment_bounds(idx: np.ndarray, pts: np.ndarray, ranges: np.ndarray, dtheta: np.ndarray,
                    params: ScanContextParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Starts, ends (exclusive) of the surfaces and the per-gap break mask (n-1,)."""
    n = idx.size
    gap = np.linalg.norm(np.diff(pts, axis=0), axis=1)  # (n-1,)
    # the spacing of neighbouring beams on a surface grows with range (and on grazing surfaces)
    near = np.minimum(ranges[:-1], ranges[1:])
    thresh = params.break_distance + 2.0 * near * dtheta
    brk = (np.diff(idx) > 2) | (gap > thresh)
    if params.bridge_gap > 0 and n >= 3:
        brk &= ~_collinear_gaps(pts, gap, params)
    starts = np.concatenate([[0], np.flatnonzero(brk) + 1])
    ends = np.concatenate([starts[1:], [n]])
    return starts, ends, brk


def geometric_cues(scan: RangeScan, params: ScanContextParams) -> Context:
    """The corners, occluding edges and sampled hits of a scan (see the module docstring).

    The occluding edges and the interpolated hits come from compiled loops (every scan, and a
    denser stored context at every new place cell); the same cues as
    :func:`geometric_cues_reference`, bit for bit."""
    return _geometric_cues(scan, params, compiled=True)


def geometric_cues_reference(scan: RangeScan, params: ScanContextParams) -> Context:
    """:func:`geometric_cues` with its loops in plain Python: the reference it is tested against."""
    return _geometric_cues(scan, params, compiled=False)


def _geometric_cues(scan: RangeScan, params: ScanContextParams, compiled: bool) -> Context:
    keep = scan.hit & (scan.ranges <= params.max_cue_range)
    idx = np.flatnonzero(keep)  # (n,) beam indices of the usable hits, in beam order
    if idx.size == 0:
        return Context.empty()
    angles = scan.angles[idx]
    ranges = scan.ranges[idx]
    pts = np.column_stack([ranges * np.cos(angles), ranges * np.sin(angles)])  # (n, 2)
    n = idx.size
    ccw = 1.0 if (scan.angles.size < 2 or scan.angles[1] > scan.angles[0]) else -1.0
    if n == 1:
        dtheta = np.zeros(0)
    else:
        dtheta = np.abs(np.diff(angles))
    starts, ends, brk = _segment_bounds(idx, pts, ranges, dtheta, params)
    seg_len = ends - starts
    seg_of = np.repeat(np.arange(starts.size), seg_len)  # (n,) surface of each point
    good_seg = seg_len >= params.min_segment_points
    good = good_seg[seg_of]
    # arc length along the surfaces (restarting at each surface)
    step = np.zeros(n)
    if n > 1:
        step[1:] = np.where(brk, 0.0, np.linalg.norm(np.diff(pts, axis=0), axis=1))
    s = np.cumsum(step)
    s_start = s[starts][seg_of]
    s_local = s - s_start

    types: list[np.ndarray] = []
    xys: list[np.ndarray] = []

    # corners: the turn of the surface over a window on each side ------------------------------
    w = params.corner_window
    lo = starts[seg_of]
    hi = ends[seg_of] - 1
    back = np.maximum(np.searchsorted(s, s - w, side="right") - 1, lo)  # last point >= w behind
    back = np.minimum(back, np.arange(n))
    fwd = np.minimum(np.searchsorted(s, s + w, side="left"), hi)
    fwd = np.maximum(fwd, np.arange(n))
    full = (s - s[back] >= 0.6 * w) & (s[fwd] - s >= 0.6 * w) & good
    v1 = pts - pts[back]
    v2 = pts[fwd] - pts
    cross = v1[:, 0] * v2[:, 1] - v1[:, 1] * v2[:, 0]
    dot = np.sum(v1 * v2, axis=1)
    turn = np.where(full, np.arctan2(cross, dot) * ccw, 0.0)
    cand = np.flatnonzero(np.abs(turn) > np.radians(params.corner_angle_deg))
    corner_idx: list[int] = []
    if cand.size:
        order = cand[np.argsort(-np.abs(turn[cand]), kind="stable")]
        corner_idx = _separated(pts, order, params.corner_min_separation).tolist()
    if corner_idx:
        ci = np.array(sorted(corner_idx))
        types.append(np.where(turn[ci] > 0, CueType.INNER_CORNER, CueType.OUTER_CORNER))
        xys.append(pts[ci])

    # occluding edges: the near end of a depth jump between neighbouring beams ------------------
    anchor = np.zeros(n, dtype=bool)  # points that stay put when the sensor moves
    if corner_idx:
        anchor[np.array(corner_idx)] = True
    if n > 1:
        jump = np.flatnonzero(brk & (np.diff(idx) <= 2))  # gap k between points k and k+1
        if compiled:
            occ = _occluding_edges(
                jump, ranges, good, seg_of, starts, ends, s, pts[:, 0].copy(), pts[:, 1].copy(),
                float(w), float(np.sin(np.radians(params.grazing_angle_deg))),
                float(params.break_distance),
            ).tolist()
        else:
            occ = _occluding_edges_reference(
                jump, ranges, good, seg_of, starts, ends, s, pts, params
            )
        if occ:
            oi = np.array(occ)
            anchor[oi] = True
            types.append(np.full(oi.size, CueType.OUTER_CORNER))
            xys.append(pts[oi])

    # hits sampled along the surfaces, one per hit_spacing of arc length ------------------------
    if params.hit_spacing > 0:
        if params.anchored_hits:
            hx = _anchored_hits(pts, s, starts, ends, good_seg, anchor, params)
            types.append(np.full(hx.shape[0], CueType.HIT))
            xys.append(hx)
        elif params.interpolate_hits:
            hits = _interpolated_hits_compiled if compiled else _interpolated_hits
            hx = hits(pts, s, starts, ends, good_seg, params.hit_spacing)
            types.append(np.full(hx.shape[0], CueType.HIT))
            xys.append(hx)
        else:
            bins = np.floor(s_local / params.hit_spacing).astype(np.int64)
            first = np.ones(n, dtype=bool)
            first[1:] = (bins[1:] != bins[:-1]) | (seg_of[1:] != seg_of[:-1])
            hi_idx = np.flatnonzero(first & good)
            types.append(np.full(hi_idx.size, CueType.HIT))
            xys.append(pts[hi_idx])

    if not types:
        return Context.empty()
    return Context(np.concatenate(types).astype(np.int8), np.concatenate(xys))


def _occluding_edges_reference(jump: np.ndarray, ranges: np.ndarray, good: np.ndarray,
                               seg_of: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                               s: np.ndarray, pts: np.ndarray, params: ScanContextParams
                               ) -> list[int]:
    """The near ends of the depth jumps ``jump`` (gap k between points k and k+1) that are
    occluding edges: not a grazing surface's end, not a gap in one surface."""
    w = params.corner_window
    occ: list[int] = []
    sin_graze = np.sin(np.radians(params.grazing_angle_deg))
    for k in jump:
        near_k, far_k = (k, k + 1) if ranges[k] < ranges[k + 1] else (k + 1, k)
        if not good[near_k] or abs(ranges[k] - ranges[k + 1]) <= params.break_distance:
            continue
        # the near surface's direction at its end, over corner_window of it
        sg = seg_of[near_k]
        lo_k, hi_k = starts[sg], ends[sg] - 1
        if near_k == hi_k:
            other = max(int(np.searchsorted(s, s[near_k] - w, side="right")) - 1, lo_k)
        else:
            other = min(int(np.searchsorted(s, s[near_k] + w, side="left")), hi_k)
        u = pts[near_k] - pts[other]
        nu = float(np.hypot(u[0], u[1]))
        if nu == 0.0:
            continue
        u /= nu
        ray = pts[near_k] / max(float(ranges[near_k]), 1e-12)
        if abs(u[0] * ray[1] - u[1] * ray[0]) < sin_graze:
            continue  # a surface seen at grazing incidence: its end slides with the sensor
        q = pts[far_k] - pts[near_k]
        if abs(u[0] * q[1] - u[1] * q[0]) <= params.break_distance:
            continue  # the far point continues the same surface: a gap, not an edge
        occ.append(int(near_k))
    return occ


@nb.njit(cache=True)
def _occluding_edges(jump, ranges, good, seg_of, starts, ends, s, px, py, w, sin_graze,
                     break_distance):  # pragma: no cover
    # _occluding_edges_reference, compiled: the same tests in the same order
    occ = np.empty(jump.shape[0], np.int64)
    m = 0
    for k in jump:
        if ranges[k] < ranges[k + 1]:
            near_k, far_k = k, k + 1
        else:
            near_k, far_k = k + 1, k
        if not good[near_k] or abs(ranges[k] - ranges[k + 1]) <= break_distance:
            continue
        sg = seg_of[near_k]
        lo_k, hi_k = starts[sg], ends[sg] - 1
        if near_k == hi_k:
            other = max(np.searchsorted(s, s[near_k] - w, side="right") - 1, lo_k)
        else:
            other = min(np.searchsorted(s, s[near_k] + w, side="left"), hi_k)
        ux = px[near_k] - px[other]
        uy = py[near_k] - py[other]
        nu = math.hypot(ux, uy)
        if nu == 0.0:
            continue
        ux /= nu
        uy /= nu
        rn = max(ranges[near_k], 1e-12)
        rx = px[near_k] / rn
        ry = py[near_k] / rn
        if abs(ux * ry - uy * rx) < sin_graze:
            continue
        qx = px[far_k] - px[near_k]
        qy = py[far_k] - py[near_k]
        if abs(ux * qy - uy * qx) <= break_distance:
            continue
        occ[m] = near_k
        m += 1
    return occ[:m]


def _anchored_hits(pts: np.ndarray, s: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                   good_seg: np.ndarray, anchor: np.ndarray, params: ScanContextParams
                   ) -> np.ndarray:
    """HIT positions (H, 2) every ``hit_spacing`` of arc length from the surfaces' anchors.

    A surface is cut at its anchors (corners, occluding edges); each piece is sampled from an
    anchored end (interpolating along the polyline), so that the samples stay on the same spots
    of the wall when the sensor moves. A piece with no anchored end (a stretch of wall that only
    ends where the field of view or the range ends) gives no HIT: its samples would slide with
    the sensor (the aperture problem, ``docs/interpretation.md``, "Cue types").
    """
    out: list[np.ndarray] = []
    step = params.hit_spacing
    for seg in np.flatnonzero(good_seg):
        a, b = int(starts[seg]), int(ends[seg]) - 1  # inclusive point range
        cuts = [a, *[k for k in range(a + 1, b) if anchor[k]], b]
        for lo, hi in zip(cuts[:-1], cuts[1:], strict=True):
            length = s[hi] - s[lo]
            if length < step:
                continue
            lo_ok, hi_ok = bool(anchor[lo]), bool(anchor[hi])
            if not (lo_ok or hi_ok):
                continue
            marks = np.arange(step, length - 0.5 * step + 1e-12, step)  # (K,) from the anchor
            if marks.size == 0:
                continue
            target = s[lo] + marks if lo_ok else s[hi] - marks
            seg_s = s[lo:hi + 1]
            xs = np.interp(target, seg_s, pts[lo:hi + 1, 0])
            ys = np.interp(target, seg_s, pts[lo:hi + 1, 1])
            out.append(np.column_stack([xs, ys]))
    return np.concatenate(out) if out else np.zeros((0, 2))


def _interpolated_hits(pts: np.ndarray, s: np.ndarray, starts: np.ndarray, ends: np.ndarray,
                       good_seg: np.ndarray, step: float) -> np.ndarray:
    """HIT positions (H, 2) every ``step`` of arc length along each surface's polyline, between
    its beams (interpolated): the samples then cover the surface evenly whatever the beams'
    spacing on it, so that a cue seen from elsewhere finds a stored one wherever it lands on the
    surface (sampling the beams themselves favours the viewpoint the place cell was made from)."""
    out: list[np.ndarray] = []
    for seg in np.flatnonzero(good_seg):
        a, b = int(starts[seg]), int(ends[seg])
        seg_s = s[a:b]
        marks = seg_s[0] + np.arange(0.0, seg_s[-1] - seg_s[0] + 1e-12, step)
        out.append(np.column_stack([np.interp(marks, seg_s, pts[a:b, 0]),
                                    np.interp(marks, seg_s, pts[a:b, 1])]))
    return np.concatenate(out) if out else np.zeros((0, 2))


def _interpolated_hits_compiled(pts: np.ndarray, s: np.ndarray, starts: np.ndarray,
                                ends: np.ndarray, good_seg: np.ndarray, step: float
                                ) -> np.ndarray:
    """:func:`_interpolated_hits` compiled (NumPy's arange and interp, written out)."""
    return _interpolated_hits_kernel(
        pts[:, 0].copy(), pts[:, 1].copy(), s, starts.astype(np.int64), ends.astype(np.int64),
        np.flatnonzero(good_seg).astype(np.int64), float(step),
    )


@nb.njit(cache=True)
def _interp_at(x, xp, fp, a, b):  # pragma: no cover
    # np.interp(x, xp[a:b], fp[a:b]) for one x, by NumPy's own steps (compiled_base.c)
    n = b - a
    if n == 1:
        return fp[a]  # x is xp[a] here
    if x > xp[b - 1]:
        return fp[b - 1]
    if x < xp[a]:
        return fp[a]
    lo, hi = a, b  # the last j with xp[j] <= x
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xp[mid] <= x:
            lo = mid
        else:
            hi = mid
    j = lo
    if j == b - 1 or xp[j] == x:
        return fp[j]
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    v = slope * (x - xp[j]) + fp[j]
    if math.isnan(v):
        v = slope * (x - xp[j + 1]) + fp[j + 1]
        if math.isnan(v) and fp[j] == fp[j + 1]:
            v = fp[j]
    return v


@nb.njit(cache=True)
def _interpolated_hits_kernel(px, py, s, starts, ends, segs, step):  # pragma: no cover
    count = 0
    for seg in segs:
        a, b = starts[seg], ends[seg]
        count += max(0, math.ceil((s[b - 1] - s[a] + 1e-12) / step))
    out = np.empty((count, 2))
    m = 0
    for seg in segs:
        a, b = starts[seg], ends[seg]
        k = max(0, math.ceil((s[b - 1] - s[a] + 1e-12) / step))
        for i in range(k):
            x = s[a] + i * step  # np.arange(0.0, ., step)[i] is i * step
            out[m, 0] = _interp_at(x, s, px, a, b)
            out[m, 1] = _interp_at(x, s, py, a, b)
            m += 1
    return out
