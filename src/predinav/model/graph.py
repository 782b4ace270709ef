"""The navigation graph (Sec. 4.5-4.7): place cells linked by the relative positions of their grid
cells, and the shortest sequences between them (Sec. 4.8, Eq. 3).

A link is an SE(2) measurement: b's pose in a's frame, the translation (``offset``) and the
rotation of b's frame relative to a's (0 in the paper's model, where every place cell's frame is
aligned with the head direction cells), with its information matrix (3 x 3, for the pose graph
of ``model.map_relaxation``) and whether it was made at a place cell's creation or by a loop
closure (a recognition). The graph may also hold a pose (x, y, heading) per place cell in one
map frame, written by the map's relaxation; without it, positions come from the links alone.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass

import numba
import numpy as np

from predinav.errors import PredinavError
from predinav.model.params import PlaceCellParams
from predinav.model.place_cell import PlaceCell


class GraphError(PredinavError, KeyError):
    """A place cell id or edge that the graph does not hold."""


@dataclass(frozen=True)
class Reach:
    """How a place cell is reached from a source through the graph's shortest sequence."""

    position: np.ndarray
    """Its position relative to the source (BU, allocentric-aligned): the sum of Eq. 3's m_k."""
    length: float
    """Length of the sequence (sum of edge lengths, BU)."""
    hops: int
    """Number of edges in the sequence."""
    previous: int | None
    """The place cell before it on the sequence (None for the source)."""


@dataclass(frozen=True)
class ReachTable:
    """Every place cell reached from a source, as arrays in the order the search first reached
    them (the order of ``reach_from``'s dict): what callers scoring all of them at once need,
    without a Reach object per place cell."""

    ids: np.ndarray
    """Place cell ids (K,), int64; the source first."""
    position: np.ndarray
    """Positions relative to the source (K, 2), BU."""
    length: np.ndarray
    """Sequence lengths (K,), BU."""
    hops: np.ndarray
    """Edges in each sequence (K,), int64."""
    previous: np.ndarray
    """The place cell before each on its sequence (K,), int64; -1 for the source."""


@numba.njit(cache=True)
def _dijkstra(degree, nbr, off_x, off_y, weight, node_id, source):  # pragma: no cover
    # NavigationGraph.reach_from_reference's search on arrays (nodes by row, each row's edges
    # in its adjacency dict's order): the same pops, the same ties, the same sums
    n = degree.shape[0]
    x = np.zeros(n)
    y = np.zeros(n)
    dist = np.zeros(n)
    hops = np.zeros(n, np.int64)
    prev = np.full(n, -1, np.int64)
    found = np.zeros(n, np.bool_)
    done = np.zeros(n, np.bool_)
    order = np.empty(n, np.int64)
    order[0] = source
    m = 1
    found[source] = True
    heap = [(0.0, np.int64(0), np.int64(source))]
    while len(heap) > 0:
        d, _, node = heapq.heappop(heap)
        if done[node]:
            continue
        done[node] = True
        hx = x[node]
        hy = y[node]
        hp = hops[node]
        for e in range(degree[node]):
            b = nbr[node, e]
            nd = d + weight[node, e]
            if not found[b] or nd < dist[b] - 1e-12:
                if not found[b]:
                    found[b] = True
                    order[m] = b
                    m += 1
                x[b] = hx + off_x[node, e]
                y[b] = hy + off_y[node, e]
                dist[b] = nd
                hops[b] = hp + 1
                prev[b] = node
                heapq.heappush(heap, (nd, node_id[b], b))
    return order[:m], x, y, dist, hops, prev


class _AdjacencyArrays:
    """The graph's adjacency as padded arrays (a row per place cell, its edges in the order of
    its adjacency dict: a replaced edge keeps its slot, a removed one closes the gap), updated
    in place so that the compiled search never waits for a rebuild."""

    def __init__(self) -> None:
        self.ids: list[int] = []
        self.row: dict[int, int] = {}
        self.degree = np.zeros(0, np.int64)
        self.nbr = np.zeros((0, 4), np.int64)
        self.off_x = np.zeros((0, 4))
        self.off_y = np.zeros((0, 4))
        self.weight = np.zeros((0, 4))

    def _grow(self, rows: int, cols: int) -> None:
        r0, c0 = self.nbr.shape
        if rows <= r0 and cols <= c0:
            return
        r1 = max(rows, r0) if rows <= r0 else max(rows, 2 * r0, 16)
        c1 = max(cols, c0) if cols <= c0 else max(cols, 2 * c0)
        for name in ("nbr", "off_x", "off_y", "weight"):
            old = getattr(self, name)
            new = np.zeros((r1, c1), old.dtype)
            new[:r0, :c0] = old
            setattr(self, name, new)
        degree = np.zeros(r1, np.int64)
        degree[:r0] = self.degree
        self.degree = degree

    def add_node(self, cell_id: int) -> None:
        self._grow(len(self.ids) + 1, self.nbr.shape[1])
        self.row[cell_id] = len(self.ids)
        self.ids.append(cell_id)

    def set_edge(self, a: int, b: int, off: np.ndarray, length: float) -> None:
        ra, rb = self.row[a], self.row[b]
        d = int(self.degree[ra])
        slots = np.flatnonzero(self.nbr[ra, :d] == rb)
        if slots.size:
            k = int(slots[0])
        else:
            self._grow(self.nbr.shape[0], d + 1)
            k = d
            self.degree[ra] = d + 1
            self.nbr[ra, k] = rb
        self.off_x[ra, k] = float(off[0])
        self.off_y[ra, k] = float(off[1])
        self.weight[ra, k] = length

    def remove_edge(self, a: int, b: int) -> None:
        ra, rb = self.row[a], self.row[b]
        d = int(self.degree[ra])
        k = int(np.flatnonzero(self.nbr[ra, :d] == rb)[0])
        for arr in (self.nbr, self.off_x, self.off_y, self.weight):
            arr[ra, k : d - 1] = arr[ra, k + 1 : d].copy()
        self.degree[ra] = d - 1


@dataclass(frozen=True)
class Link:
    """One edge as seen from its end ``a``: b's pose in a's frame, and how well it is known."""

    offset: np.ndarray
    """b's position in a's frame (2,), BU."""
    rotation: float
    """b's frame relative to a's (rad): a heading h in b's frame is h + rotation in a's."""
    information: np.ndarray | None
    """Information matrix (3, 3) of (x, y, heading) in a's frame, or None when not measured."""
    closure: bool
    """Made by a loop closure (a recognition) rather than at the creation of b or a."""

    @property
    def pose(self) -> np.ndarray:
        """(x, y, rotation) (3,): b's pose in a's frame."""
        return np.array([self.offset[0], self.offset[1], self.rotation])


def _inverse_information(info: np.ndarray, offset: np.ndarray, rotation: float) -> np.ndarray:
    """The information of the inverse pose: the first-order propagation through SE(2)'s inverse
    (J^-T I J^-1 with J the inverse's Jacobian at the measured pose)."""
    c, s = math.cos(rotation), math.sin(rotation)
    x, y = float(offset[0]), float(offset[1])
    # inverse: (-R^T t, -theta); d/d(x, y, theta)
    jac = np.array(
        [
            [-c, -s, s * x - c * y],
            [s, -c, c * x + s * y],
            [0.0, 0.0, -1.0],
        ]
    )
    jinv = np.linalg.inv(jac)
    out = jinv.T @ info @ jinv
    return 0.5 * (out + out.T)


class NavigationGraph:
    """Place cells (nodes) and edges storing the position of one end relative to the other."""

    def __init__(self, place_cell_params: PlaceCellParams | None = None) -> None:
        self.place_cell_params = place_cell_params or PlaceCellParams()
        self._cells: dict[int, PlaceCell] = {}
        self._adj: dict[int, dict[int, np.ndarray]] = {}
        """Translations by a then b: b's position relative to a (the reverse is its negation, the
        paper's aligned frames; ``edge_pose`` gives the exact SE(2) inverse)."""
        self._links: dict[tuple[int, int], tuple[float, np.ndarray | None, bool]] = {}
        """Per edge, keyed (a, b) as linked: (rotation, information, closure)."""
        self._poses: dict[int, np.ndarray] = {}
        """Place cell poses (x, y, heading) in the map frame, when the map is relaxed."""
        self._length: dict[tuple[int, int], float] = {}
        """Edge lengths by (a, b), both directions (Dijkstra's weights)."""
        self._next_id = 0
        self._arrays = _AdjacencyArrays()
        """The adjacency again, as arrays for the compiled search, kept in step by every change."""
        self.version = 0
        """Incremented at every change of nodes or edges (callers cache on it)."""

    # nodes --------------------------------------------------------------------------------------
    def add_place_cell(
        self,
        types: np.ndarray,
        xy: np.ndarray,
        grid_cells: tuple[tuple[int, int], ...] = (),
        counts: np.ndarray | None = None,
        heading: float | None = None,
    ) -> PlaceCell:
        """A new place cell with the given stored context (already in its own frame), the
        agent's heading in that frame when it was recorded and, when restoring a saved one,
        its per-cue observation counts."""
        pc = PlaceCell(
            self._next_id, types, xy, self.place_cell_params, grid_cells, counts, heading
        )
        self._cells[pc.id] = pc
        self._adj[pc.id] = {}
        self._next_id += 1
        self._arrays.add_node(pc.id)
        self.version += 1
        return pc

    def __len__(self) -> int:
        return len(self._cells)

    def __contains__(self, cell_id: object) -> bool:
        return cell_id in self._cells

    def __getitem__(self, cell_id: int) -> PlaceCell:
        try:
            return self._cells[cell_id]
        except KeyError:
            raise GraphError(f"no place cell with id {cell_id!r}") from None

    @property
    def place_cells(self) -> tuple[PlaceCell, ...]:
        """All place cells, in order of creation."""
        return tuple(self._cells.values())

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(self._cells)

    # edges --------------------------------------------------------------------------------------
    def link(
        self,
        a: int,
        b: int,
        offset: np.ndarray,
        rotation: float = 0.0,
        information: np.ndarray | None = None,
        closure: bool = False,
    ) -> None:
        """Connect a and b; ``offset`` is b's position relative to a (BU), ``rotation`` b's frame
        relative to a's (rad), ``information`` (3, 3) how well (x, y, rotation) are known, and
        ``closure`` whether a loop closure made it. Replaces an old edge."""
        self[a], self[b]  # noqa: B018 - validates both ids
        if a == b:
            raise GraphError(f"cannot link place cell {a} to itself")
        off = np.asarray(offset, float).reshape(2).copy()
        rot = float(rotation)
        if not (math.isfinite(rot) and np.all(np.isfinite(off))):
            raise GraphError(f"link {a}-{b}: offset and rotation must be finite")
        info = None
        if information is not None:
            info = np.asarray(information, float).reshape(3, 3).copy()
            if not np.all(np.isfinite(info)) or not np.allclose(info, info.T):
                raise GraphError(f"link {a}-{b}: information must be finite and symmetric")
        if b in self._adj[a]:
            self._links.pop((a, b), None)
            self._links.pop((b, a), None)
        self._adj[a][b] = off
        self._adj[b][a] = -off
        self._links[(a, b)] = (rot, info, bool(closure))
        length = float(np.hypot(off[0], off[1]))
        self._length[(a, b)] = self._length[(b, a)] = length
        self._arrays.set_edge(a, b, off, length)
        self._arrays.set_edge(b, a, -off, length)
        self.version += 1

    def unlink(self, a: int, b: int) -> None:
        """Remove the edge between a and b (Sec. 4.7: a neighbour with negative activity)."""
        if b not in self._adj.get(a, {}):
            raise GraphError(f"no edge between place cells {a} and {b}")
        del self._adj[a][b]
        del self._adj[b][a]
        del self._length[(a, b)], self._length[(b, a)]
        self._links.pop((a, b), None)
        self._links.pop((b, a), None)
        self._arrays.remove_edge(a, b)
        self._arrays.remove_edge(b, a)
        self.version += 1

    def edge(self, a: int, b: int) -> Link:
        """The edge between a and b as seen from a (the exact SE(2) inverse when it was linked
        from b)."""
        if b not in self._adj.get(a, {}):
            raise GraphError(f"no edge between place cells {a} and {b}")
        stored = self._links.get((a, b))
        if stored is not None:
            rot, info, closure = stored
            return Link(self._adj[a][b].copy(), rot, None if info is None else info.copy(), closure)
        rot, info, closure = self._links[(b, a)]
        off = self._adj[b][a]
        if rot == 0.0:
            inv_off = -off
        else:
            c, s = math.cos(rot), math.sin(rot)
            inv_off = -np.array([c * off[0] + s * off[1], -s * off[0] + c * off[1]])
        inv_info = None if info is None else _inverse_information(info, off, rot)
        return Link(inv_off, -rot, inv_info, closure)

    def edge_pose(self, a: int, b: int) -> np.ndarray:
        """b's pose (x, y, rotation) (3,) in a's frame, through their edge."""
        return self.edge(a, b).pose

    def links(self) -> list[tuple[int, int, Link]]:
        """Every edge once, as linked (a, b, Link), in the order they were made."""
        return [(a, b, self.edge(a, b)) for (a, b) in self._links]

    # poses ----------------------------------------------------------------------------------
    def set_poses(self, poses: dict[int, np.ndarray]) -> None:
        """Replace the place cells' poses (x, y, heading) in the map frame (the map's
        relaxation writes them; place cells left out have none)."""
        out = {}
        for k, p in poses.items():
            self[k]  # noqa: B018
            v = np.asarray(p, float).reshape(3)
            if not np.all(np.isfinite(v)):
                raise GraphError(f"place cell {k}'s pose must be finite, got {v.tolist()}")
            out[int(k)] = v.copy()
        self._poses = out
        self.version += 1

    def set_pose(self, cell_id: int, pose: np.ndarray) -> None:
        """Set one place cell's pose (x, y, heading) in the map frame."""
        self[cell_id]  # noqa: B018
        v = np.asarray(pose, float).reshape(3)
        if not np.all(np.isfinite(v)):
            raise GraphError(f"place cell {cell_id}'s pose must be finite, got {v.tolist()}")
        self._poses[int(cell_id)] = v.copy()
        self.version += 1

    def clear_poses(self) -> None:
        """Forget every pose (positions come from the links again)."""
        if self._poses:
            self._poses = {}
            self.version += 1

    @property
    def has_poses(self) -> bool:
        """Whether the graph holds relaxed poses (see ``model.map_relaxation``)."""
        return bool(self._poses)

    def pose(self, cell_id: int) -> np.ndarray | None:
        """The place cell's pose (x, y, heading) (3,) in the map frame, or None."""
        p = self._poses.get(cell_id)
        return None if p is None else p.copy()

    def poses(self) -> dict[int, np.ndarray]:
        """Every place cell's pose in the map frame (empty without relaxation)."""
        return {k: v.copy() for k, v in self._poses.items()}

    def has_edge(self, a: int, b: int) -> bool:
        return b in self._adj.get(a, {})

    def neighbours(self, a: int) -> dict[int, np.ndarray]:
        """The neighbours of a with their positions relative to a."""
        self[a]  # noqa: B018
        return {k: v.copy() for k, v in self._adj[a].items()}

    def edges(self) -> list[tuple[int, int, np.ndarray]]:
        """Every edge once, as (a, b, position of b relative to a) with a < b."""
        return [(a, b, off.copy()) for a, nb in self._adj.items() for b, off in nb.items() if a < b]

    # shortest sequences (Sec. 4.8, Eq. 3) --------------------------------------------------------
    def reach_from(self, source: int) -> dict[int, Reach]:
        """Dijkstra on edge lengths from ``source``: every reachable place cell's Reach."""
        t = self.reach_table(source)
        xy = t.position.tolist()
        return {
            k: Reach(np.array(p), length, hops, None if prev < 0 else prev)
            for k, p, length, hops, prev in zip(
                t.ids.tolist(), xy, t.length.tolist(), t.hops.tolist(), t.previous.tolist(),
                strict=True,
            )
        }

    def reach_table(self, source: int) -> ReachTable:
        """``reach_from`` as arrays (compiled: the search runs for every view that may close a
        loop, over every place cell)."""
        self[source]  # noqa: B018
        arr = self._arrays
        n = len(arr.ids)
        ids = np.asarray(arr.ids, np.int64)
        order, x, y, dist, hops, prev = _dijkstra(
            arr.degree[:n], arr.nbr[:n], arr.off_x[:n], arr.off_y[:n], arr.weight[:n], ids,
            np.int64(arr.row[source]),
        )
        previous = np.where(prev[order] < 0, -1, ids[np.maximum(prev[order], 0)])
        return ReachTable(
            ids[order], np.column_stack([x[order], y[order]]), dist[order], hops[order], previous
        )

    def reach_from_reference(self, source: int) -> dict[int, Reach]:
        """``reach_from`` as a plain Python Dijkstra: the reference the compiled search is tested
        against."""
        self[source]  # noqa: B018
        # (x, y, length, hops, previous) as plain floats while searching: the same sums in the
        # same order as with arrays, without an array per relaxed edge
        best: dict[int, tuple[float, float, float, int, int | None]] = {
            source: (0.0, 0.0, 0.0, 0, None)
        }
        heap: list[tuple[float, int, int]] = [(0.0, 0, source)]
        done: set[int] = set()
        lengths = self._length
        while heap:
            dist, _, node = heapq.heappop(heap)
            if node in done:
                continue
            done.add(node)
            hx, hy, _, hops, _ = best[node]
            for nb, off in self._adj[node].items():
                nd = dist + lengths[(node, nb)]
                old = best.get(nb)
                if old is None or nd < old[2] - 1e-12:
                    best[nb] = (hx + float(off[0]), hy + float(off[1]), nd, hops + 1, node)
                    heapq.heappush(heap, (nd, nb, nb))
        return {
            k: Reach(np.array([x, y]), length, hops, prev)
            for k, (x, y, length, hops, prev) in best.items()
        }

    def shortest_path(self, a: int, b: int) -> list[int] | None:
        """The shortest sequence of place cells from a to b (both included), or None."""
        self[b]  # noqa: B018
        reach = self.reach_from(a)
        if b not in reach:
            return None
        path = [b]
        while path[-1] != a:
            prev = reach[path[-1]].previous
            assert prev is not None
            path.append(prev)
        return path[::-1]

    def relative_position(self, a: int, b: int) -> np.ndarray | None:
        """b's position relative to a through the shortest sequence (Eq. 3 without the agent's
        own pose), or None when b cannot be reached from a."""
        self[b]  # noqa: B018
        r = self.reach_from(a).get(b)
        return None if r is None else r.position.copy()
