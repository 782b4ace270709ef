"""Cue detection from per-ray data: the objects of a context (Sec. 5.1; ``docs/interpretation.md``,
"Cue types").

Cues are objects, not rays (rays sliding along a wall would make motion along it invisible).
Everything here works from what a sensor reports per ray, never from a map:

**With faces** (the simulated eye: per ray the range, the colour, the block face hit, where along
it, and its normal, as a camera sees block outlines), ``detect_face_cues`` gives, exactly:

- one cue per visible face (seen by at least ``min_rays_per_face`` rays) at the face's centre,
  typed by the block's colour;
- INNER_CORNER (re-entrant, concave seen from free space) and OUTER_CORNER (salient, convex)
  where two faces seen by neighbouring rays meet at right angles, at the intersection of their
  lines (exact);
- OUTER_CORNER at an occluding edge: where a face ends between two rays and what lies beyond is
  farther (or nothing), the near face's end;
- COLOUR_CHANGE where two faces on the same line meet and differ in colour, at their junction.

**Without faces** (a range scanner: only angles and ranges, maybe colours),
``detect_geometric_cues`` segments the scan at depth jumps (adaptive breakpoint detector),
splits each run into straight pieces (Douglas-Peucker), and reports corners where neighbouring
pieces turn (at the intersection of their fitted lines), outer corners at the near side of depth
jumps, colour changes between rays of a run (at their midpoint), and subsampled hit points
(typed by colour, or HIT without colour).

Rays are ordered by increasing angle (egocentric, counter-clockwise, 0 = straight ahead); the
output is a Context in the same egocentric frame (x forward, y left), noise-free: the depth model
and noise are applied afterwards (``predinav.perception.depth.perceive``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from predinav.context import Context, CueType
from predinav.errors import ContextError

_INNER = int(CueType.INNER_CORNER)
_OUTER = int(CueType.OUTER_CORNER)
_CHANGE = int(CueType.COLOUR_CHANGE)
_HIT = int(CueType.HIT)


@dataclass(frozen=True)
class CueParams:
    """Parameters of cue detection (Sec. 5.1; ``docs/interpretation.md``, "Cue types").

    Face path: ``min_rays_per_face`` (a face seen by fewer rays gives no face cue; 1 = every face
    the eye sees), ``face_length`` (BU, a block's side), ``point_tolerance`` (BU, when two face
    ends are the same point). Both paths: ``max_range`` (BU, hits beyond are ignored).
    Geometric path (range scans): ``breakpoint_angle_deg`` (lambda of the adaptive breakpoint
    detector: a jump between neighbouring hits larger than r sin(dtheta) / sin(lambda - dtheta)
    + 3 ``range_sigma`` splits the scan), ``split_tolerance`` (BU, Douglas-Peucker),
    ``corner_min_angle_deg`` (turn between pieces that makes a corner), ``min_run_points`` (runs
    with fewer hits are ignored), ``hit_stride`` (one HIT cue every that many rays of a run),
    ``miss_is_edge`` (whether a ray that hits nothing next to a run makes its end an edge).
    """

    min_rays_per_face: int = 1
    face_length: float = 1.0
    point_tolerance: float = 1e-6
    max_range: float = math.inf
    breakpoint_angle_deg: float = 10.0
    range_sigma: float = 0.01
    split_tolerance: float = 0.05
    corner_min_angle_deg: float = 30.0
    min_run_points: int = 3
    hit_stride: int = 5
    miss_is_edge: bool = True

    def __post_init__(self) -> None:
        if self.min_rays_per_face < 1:
            raise ContextError(f"min_rays_per_face must be >= 1, got {self.min_rays_per_face}")
        if not self.face_length > 0:
            raise ContextError(f"face_length must be > 0, got {self.face_length}")
        if not self.point_tolerance > 0:
            raise ContextError(f"point_tolerance must be > 0, got {self.point_tolerance}")
        if not self.max_range > 0:
            raise ContextError(f"max_range must be > 0, got {self.max_range}")
        if not 0 < self.breakpoint_angle_deg < 90:
            raise ContextError(
                f"breakpoint_angle_deg must be in (0, 90), got {self.breakpoint_angle_deg}"
            )
        if not self.range_sigma >= 0 or not self.split_tolerance > 0:
            raise ContextError("range_sigma must be >= 0 and split_tolerance > 0")
        if not 0 < self.corner_min_angle_deg < 180:
            raise ContextError(
                f"corner_min_angle_deg must be in (0, 180), got {self.corner_min_angle_deg}"
            )
        if self.min_run_points < 1 or self.hit_stride < 1:
            raise ContextError("min_run_points and hit_stride must be >= 1")


def _check_rays(angles: np.ndarray, ranges: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    angles = np.ascontiguousarray(angles, dtype=np.float64)
    ranges = np.ascontiguousarray(ranges, dtype=np.float64)
    if angles.ndim != 1 or angles.shape != ranges.shape:
        raise ContextError(
            f"ray angles {angles.shape} and ranges {ranges.shape} must be equal 1-D shapes"
        )
    if not np.all(np.isfinite(angles)):
        raise ContextError("ray angles must be finite")
    if angles.size > 1 and not np.all(np.diff(angles) > 0):
        raise ContextError("ray angles must be strictly increasing (counter-clockwise order)")
    if np.any(np.isnan(ranges)) or np.any(ranges < 0):
        raise ContextError("ray ranges must be >= 0 (inf for no hit), not NaN")
    return angles, ranges


def detect_cues(
    angles: np.ndarray,
    ranges: np.ndarray,
    colours: np.ndarray | None = None,
    face_ids: np.ndarray | None = None,
    face_u: np.ndarray | None = None,
    normals: np.ndarray | None = None,
    params: CueParams | None = None,
) -> Context:
    """The cues of one view from its ray data (egocentric, noise-free).

    With ``face_ids``, ``face_u`` and ``normals`` (egocentric, (n, 2)) the exact face path is used
    (``detect_face_cues``); otherwise the geometric path for range scans
    (``detect_geometric_cues``), typed by ``colours`` when given, else HIT.
    ``colours`` are CueType values per ray, -1 where nothing was hit.
    """
    params = params or CueParams()
    if face_ids is not None and face_u is not None and normals is not None:
        if colours is None:
            raise ContextError("the face path of detect_cues needs the colours of the rays")
        return detect_face_cues(angles, ranges, colours, face_ids, face_u, normals, params)
    return detect_geometric_cues(angles, ranges, colours, params)


# --- the face path (simulated eye) -----------------------------------------------------------


@numba.njit(cache=True, nogil=True)
def _cross(ax, ay, bx, by):
    return ax * by - ay * bx


@numba.njit(cache=True, nogil=True)
def _face_cues_kernel(
    angles, ranges, colours, face_ids, face_u, normals, min_rays, face_len, tol, max_range,
    out_types, out_xy,
):  # fmt: skip
    n = angles.shape[0]
    valid = np.zeros(n, np.bool_)
    px = np.zeros(n)
    py = np.zeros(n)
    cx = np.zeros(n)
    cy = np.zeros(n)
    ex_plus = np.zeros(n)
    ey_plus = np.zeros(n)
    ex_minus = np.zeros(n)
    ey_minus = np.zeros(n)
    tpx = np.zeros(n)  # unit direction along the face toward increasing ray angle
    tpy = np.zeros(n)
    dirx = np.cos(angles)
    diry = np.sin(angles)
    half = 0.5 * face_len
    for i in range(n):
        r = ranges[i]
        if colours[i] < 0 or face_ids[i] < 0 or not (r <= max_range) or not math.isfinite(r):
            continue
        valid[i] = True
        px[i] = r * dirx[i]
        py[i] = r * diry[i]
        tx = -normals[i, 1]
        ty = normals[i, 0]
        cx[i] = px[i] + (0.5 - face_u[i]) * face_len * tx
        cy[i] = py[i] + (0.5 - face_u[i]) * face_len * ty
        sgn = 1.0 if _cross(px[i], py[i], tx, ty) >= 0.0 else -1.0
        tpx[i] = sgn * tx
        tpy[i] = sgn * ty
        ex_plus[i] = cx[i] + sgn * half * tx
        ey_plus[i] = cy[i] + sgn * half * ty
        ex_minus[i] = cx[i] - sgn * half * tx
        ey_minus[i] = cy[i] - sgn * half * ty

    m = 0
    # one cue per face seen by at least min_rays rays, in order of first sight
    ids = np.where(valid, face_ids, np.int64(-1))
    order = np.argsort(ids, kind="mergesort")
    count = np.zeros(n, np.int64)
    first = np.full(n, -1, np.int64)
    k = 0
    while k < n:
        j = k
        while j < n and ids[order[j]] == ids[order[k]]:
            j += 1
        if ids[order[k]] >= 0:
            count[order[k]] = j - k  # mergesort is stable: order[k] is the first ray
            first[order[k]] = 1
        k = j
    for i in range(n):
        if first[i] == 1 and count[i] >= min_rays:
            out_types[m] = colours[i]
            out_xy[m, 0] = cx[i]
            out_xy[m, 1] = cy[i]
            m += 1
    m_faces = m

    # punctual cues at the transitions between neighbouring rays
    for i in range(n - 1):
        a = i
        b = i + 1
        ha = valid[a]
        hb = valid[b]
        if not ha and not hb:
            continue
        if ha and hb and face_ids[a] == face_ids[b]:
            continue
        in_a = False
        in_b = False
        if ha:
            ea = math.hypot(ex_plus[a], ey_plus[a])
            in_a = _cross(ex_plus[a], ey_plus[a], dirx[b], diry[b]) >= -1e-9 * (1.0 + ea)
        if hb:
            eb = math.hypot(ex_minus[b], ey_minus[b])
            in_b = _cross(dirx[a], diry[a], ex_minus[b], ey_minus[b]) >= -1e-9 * (1.0 + eb)
        if ha and hb:
            nax = normals[a, 0]
            nay = normals[a, 1]
            nbx = normals[b, 0]
            nby = normals[b, 1]
            dot = nax * nbx + nay * nby
            if dot > 0.5:
                offset = nax * (cx[a] - cx[b]) + nay * (cy[a] - cy[b])
                if abs(offset) < tol:
                    # the same line: a colour change where the faces meet, never an edge
                    if (
                        in_a
                        and in_b
                        and colours[a] != colours[b]
                        and math.hypot(ex_plus[a] - ex_minus[b], ey_plus[a] - ey_minus[b]) < tol
                    ):
                        out_types[m] = _CHANGE
                        out_xy[m, 0] = ex_plus[a]
                        out_xy[m, 1] = ey_plus[a]
                        m += 1
                    continue
            elif abs(dot) < 0.5:
                # perpendicular lines: X on line a with nb . (X - cb) = 0
                tax = -nay
                tay = nax
                den = nbx * tax + nby * tay
                s = (nbx * (cx[b] - cx[a]) + nby * (cy[b] - cy[a])) / den
                xx = cx[a] + s * tax
                xy = cy[a] + s * tay
                ja = math.hypot(xx - ex_plus[a], xy - ey_plus[a]) < tol
                jb = math.hypot(xx - ex_minus[b], xy - ey_minus[b]) < tol
                # only faces that meet make a corner: if unseen faces could lie between the
                # two rays, the ray data cannot tell a corner from an opening, so say nothing
                if ja and jb:
                    concave = nax * (cx[b] - xx) + nay * (cy[b] - xy) > 0.0
                    out_types[m] = _INNER if concave else _OUTER
                    out_xy[m, 0] = xx
                    out_xy[m, 1] = xy
                    m += 1
                    continue
        # an occluding edge: the near face ends between the two rays. Its end is certain only
        # if the face's line reaches the other ray within one face length (else further faces
        # on that line may lie unseen between the rays, and the edge is dropped, not guessed)
        if in_a and (not hb or math.hypot(ex_plus[a], ey_plus[a]) < ranges[b]):
            rate = -_cross(tpx[a], tpy[a], dirx[b], diry[b])
            if rate > 1e-12:
                reach = _cross(ex_plus[a], ey_plus[a], dirx[b], diry[b]) / rate
                if reach <= face_len + tol:
                    out_types[m] = _OUTER
                    out_xy[m, 0] = ex_plus[a]
                    out_xy[m, 1] = ey_plus[a]
                    m += 1
        if in_b and (not ha or math.hypot(ex_minus[b], ey_minus[b]) < ranges[a]):
            rate = _cross(dirx[a], diry[a], tpx[b], tpy[b])
            if rate > 1e-12:
                reach = _cross(dirx[a], diry[a], ex_minus[b], ey_minus[b]) / rate
                if reach <= face_len + tol:
                    out_types[m] = _OUTER
                    out_xy[m, 0] = ex_minus[b]
                    out_xy[m, 1] = ey_minus[b]
                    m += 1

    # the same punctual cue found twice (same type, same point) is kept once
    keep = np.ones(m, np.bool_)
    for i in range(m_faces, m):
        for j in range(m_faces, i):
            if (
                keep[j]
                and out_types[j] == out_types[i]
                and abs(out_xy[i, 0] - out_xy[j, 0]) < tol
                and abs(out_xy[i, 1] - out_xy[j, 1]) < tol
            ):
                keep[i] = False
                break
    w = 0
    for i in range(m):
        if keep[i]:
            out_types[w] = out_types[i]
            out_xy[w, 0] = out_xy[i, 0]
            out_xy[w, 1] = out_xy[i, 1]
            w += 1
    return w


def detect_face_cues(
    angles: np.ndarray,
    ranges: np.ndarray,
    colours: np.ndarray,
    face_ids: np.ndarray,
    face_u: np.ndarray,
    normals: np.ndarray,
    params: CueParams | None = None,
) -> Context:
    """Face cues and corners from rays that know the face they hit (the simulated eye).

    ``normals`` (n, 2) are the outward normals of the faces hit, in the egocentric frame;
    ``face_u`` the position of each hit along its face in the face's counter-clockwise outline
    direction (tangent = normal rotated by +90 degrees), in [0, 1].
    """
    params = params or CueParams()
    angles, ranges = _check_rays(angles, ranges)
    n = angles.shape[0]
    colours = np.ascontiguousarray(colours, dtype=np.int64)
    face_ids = np.ascontiguousarray(face_ids, dtype=np.int64)
    face_u = np.ascontiguousarray(face_u, dtype=np.float64)
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    if colours.shape != (n,) or face_ids.shape != (n,) or face_u.shape != (n,):
        raise ContextError("colours, face_ids and face_u must have one value per ray")
    if normals.shape != (n, 2):
        raise ContextError(f"normals must have shape ({n}, 2), got {normals.shape}")
    return _face_cues_unchecked(angles, ranges, colours, face_ids, face_u, normals, params)


def _face_cues_unchecked(angles, ranges, colours, face_ids, face_u, normals, params) -> Context:
    """``detect_face_cues`` without its input checks (for the simulated eye's own rays)."""
    n = angles.shape[0]
    out_types = np.empty(3 * n + 1, np.int8)
    out_xy = np.empty((3 * n + 1, 2))
    m = _face_cues_kernel(
        angles, ranges, colours, face_ids, face_u, normals, params.min_rays_per_face,
        params.face_length, params.point_tolerance, params.max_range, out_types, out_xy,
    )  # fmt: skip
    return Context(out_types[:m], out_xy[:m])


# --- the geometric path (range scans) ---------------------------------------------------------


def _douglas_peucker(pts: np.ndarray, tol: float) -> list[int]:
    """Indices of the polyline vertices of ``pts`` (M, 2) kept by Douglas-Peucker."""
    keep = [0, len(pts) - 1]
    stack = [(0, len(pts) - 1)]
    while stack:
        i, j = stack.pop()
        if j - i < 2:
            continue
        a, b = pts[i], pts[j]
        ab = b - a
        norm = float(np.hypot(ab[0], ab[1]))
        seg = pts[i + 1 : j] - a
        if norm > 0:
            dev = np.abs(ab[0] * seg[:, 1] - ab[1] * seg[:, 0]) / norm
        else:
            dev = np.hypot(seg[:, 0], seg[:, 1])
        k = int(np.argmax(dev))
        if dev[k] > tol:
            mid = i + 1 + k
            keep.append(mid)
            stack.append((i, mid))
            stack.append((mid, j))
    return sorted(set(keep))


def _fit_line(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Total least squares line through pts (K >= 2): (a point, a unit direction)."""
    if len(pts) < 2:
        return None
    centre = pts.mean(axis=0)
    _, _, vt = np.linalg.svd(pts - centre)
    return centre, vt[0]


def _intersect(l1, l2) -> np.ndarray | None:
    (p, u), (q, v) = l1, l2
    den = u[0] * v[1] - u[1] * v[0]
    if abs(den) < 1e-9:
        return None
    s = ((q[0] - p[0]) * v[1] - (q[1] - p[1]) * v[0]) / den
    return p + s * u


def _is_full_circle(angles: np.ndarray) -> bool:
    step = float(np.median(np.diff(angles)))
    return float(angles[-1] - angles[0]) + 1.5 * step >= 2 * math.pi


def detect_geometric_cues(
    angles: np.ndarray,
    ranges: np.ndarray,
    colours: np.ndarray | None = None,
    params: CueParams | None = None,
) -> Context:
    """Corners, edges, colour changes and subsampled hits from angles and ranges alone.

    For real range scans (no faces). Ranges that are inf, 0 or beyond ``max_range`` are misses.
    Without ``colours`` the subsampled hits are HIT cues and there are no colour changes.
    A scan that covers the full circle is treated as closed (its last ray neighbours its first).
    """
    params = params or CueParams()
    angles, ranges = _check_rays(angles, ranges)
    n = angles.shape[0]
    if colours is not None:
        colours = np.asarray(colours, dtype=np.int64)
        if colours.shape != (n,):
            raise ContextError("colours must have one value per ray")
    valid = np.isfinite(ranges) & (ranges > 0) & (ranges <= params.max_range)
    if colours is not None:
        valid &= colours >= 0
    r = np.where(valid, ranges, 0.0)
    pts = np.stack([r * np.cos(angles), r * np.sin(angles)], axis=1)  # (n, 2)
    lam = math.radians(params.breakpoint_angle_deg)
    if n > 2 and _is_full_circle(angles):
        # a 360 degree scan: start it at a break (a jump or a miss), else in the middle of its
        # longest straight piece, so that no run or corner crosses the seam
        nxt = np.roll(np.arange(n), -1)
        dtheta = np.mod(angles[nxt] - angles, 2 * math.pi)
        d_max = r * np.sin(dtheta) / np.sin(np.maximum(lam - dtheta, 1e-6))
        d_max += 3.0 * params.range_sigma
        brk = ~(valid & valid[nxt]) | (np.hypot(*(pts[nxt] - pts).T) > d_max)
        if brk.any():
            k = int(np.flatnonzero(brk)[0]) + 1
        else:
            verts = _douglas_peucker(pts, params.split_tolerance)
            spans = np.diff(verts)
            j = int(np.argmax(spans))
            k = int(verts[j] + spans[j] // 2)
        if 0 < k < n:
            order = np.r_[k:n, 0:k]
            angles = np.r_[angles[k:], angles[:k] + 2 * math.pi]
            ranges, valid, r, pts = ranges[order], valid[order], r[order], pts[order]
            if colours is not None:
                colours = colours[order]

    types: list[int] = []
    xy: list[np.ndarray] = []

    # runs of neighbouring hits without a depth jump
    runs: list[tuple[int, int]] = []
    start = -1
    for i in range(n):
        if not valid[i]:
            if start >= 0:
                runs.append((start, i - 1))
                start = -1
            continue
        if start < 0:
            start = i
            continue
        dtheta = angles[i] - angles[i - 1]
        d_max = r[i - 1] * math.sin(dtheta) / math.sin(max(lam - dtheta, 1e-6))
        d_max += 3.0 * params.range_sigma
        if float(np.hypot(*(pts[i] - pts[i - 1]))) > d_max:
            runs.append((start, i - 1))
            start = i
    if start >= 0:
        runs.append((start, n - 1))

    cos_min = math.cos(math.radians(params.corner_min_angle_deg))
    for a, b in runs:
        if b - a + 1 < params.min_run_points:
            continue
        run = pts[a : b + 1]
        verts = _douglas_peucker(run, params.split_tolerance)
        # straight pieces: spans of the polyline with hits inside them (a span of one step
        # only bridges a corner that lies between two rays)
        lines = []
        for v0, v1 in zip(verts[:-1], verts[1:], strict=True):
            if v1 - v0 >= 2:
                inner_pts = run[v0 + 1 : v1] if v1 - v0 >= 3 else run[v0 : v1 + 1]
                fit = _fit_line(inner_pts)
                if fit is not None:
                    direction = run[v1] - run[v0]
                    if float(fit[1] @ direction) < 0:
                        fit = (fit[0], -fit[1])
                    lines.append((v0, v1, fit))
        for (_, e0, la), (s1, _, lb) in zip(lines[:-1], lines[1:], strict=True):
            if s1 - e0 > 2 or float(la[1] @ lb[1]) > cos_min:
                continue
            bridge = 0.5 * (run[e0] + run[s1])
            corner = _intersect(la, lb)
            span = float(np.hypot(*(run[min(s1 + 1, len(run) - 1)] - run[max(e0 - 1, 0)])))
            if (
                corner is None
                or float(np.hypot(*(corner - bridge))) > span + params.split_tolerance
            ):
                corner = bridge
            cross = la[1][0] * lb[1][1] - la[1][1] * lb[1][0]
            types.append(_INNER if cross > 0 else _OUTER)
            xy.append(corner)
        # ends of the run next to a jump: the near side is an occluding edge
        for end, other in ((a, a - 1), (b, b + 1)):
            if not 0 <= other < n:
                continue
            if valid[other]:
                if ranges[end] < ranges[other]:
                    types.append(_OUTER)
                    xy.append(pts[end])
            elif params.miss_is_edge:
                types.append(_OUTER)
                xy.append(pts[end])
        if colours is not None:
            change = np.flatnonzero(colours[a:b] != colours[a + 1 : b + 1])
            for k in change:
                types.append(_CHANGE)
                xy.append(0.5 * (run[k] + run[k + 1]))
        for k in range(0, b - a + 1, params.hit_stride):
            types.append(int(colours[a + k]) if colours is not None else _HIT)
            xy.append(run[k])
    if not types:
        return Context.empty()
    return Context(np.array(types, dtype=np.int8), np.array(xy))
