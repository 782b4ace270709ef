"""The navigation graph (Sec. 4.5-4.7): place cells linked by the relative positions of their grid
cells, and the shortest sequences between them (Sec. 4.8, Eq. 3)."""

from __future__ import annotations

import heapq
from dataclasses import dataclass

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


class NavigationGraph:
    """Place cells (nodes) and edges storing the position of one end relative to the other."""

    def __init__(self, place_cell_params: PlaceCellParams | None = None) -> None:
        self.place_cell_params = place_cell_params or PlaceCellParams()
        self._cells: dict[int, PlaceCell] = {}
        self._adj: dict[int, dict[int, np.ndarray]] = {}
        self._length: dict[tuple[int, int], float] = {}
        """Edge lengths by (a, b), both directions (Dijkstra's weights)."""
        self._next_id = 0
        self.version = 0
        """Incremented at every change of nodes or edges (callers cache on it)."""

    # nodes --------------------------------------------------------------------------------------
    def add_place_cell(
        self,
        types: np.ndarray,
        xy: np.ndarray,
        grid_cells: tuple[tuple[int, int], ...] = (),
        counts: np.ndarray | None = None,
    ) -> PlaceCell:
        """A new place cell with the given stored context (already in its own frame) and,
        when restoring a saved one, its per-cue observation counts."""
        pc = PlaceCell(self._next_id, types, xy, self.place_cell_params, grid_cells, counts)
        self._cells[pc.id] = pc
        self._adj[pc.id] = {}
        self._next_id += 1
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
    def link(self, a: int, b: int, offset: np.ndarray) -> None:
        """Connect a and b; ``offset`` is b's position relative to a (BU). Replaces an old edge."""
        self[a], self[b]  # noqa: B018 - validates both ids
        if a == b:
            raise GraphError(f"cannot link place cell {a} to itself")
        off = np.asarray(offset, float).reshape(2).copy()
        self._adj[a][b] = off
        self._adj[b][a] = -off
        self._length[(a, b)] = self._length[(b, a)] = float(np.hypot(off[0], off[1]))
        self.version += 1

    def unlink(self, a: int, b: int) -> None:
        """Remove the edge between a and b (Sec. 4.7: a neighbour with negative activity)."""
        if b not in self._adj.get(a, {}):
            raise GraphError(f"no edge between place cells {a} and {b}")
        del self._adj[a][b]
        del self._adj[b][a]
        del self._length[(a, b)], self._length[(b, a)]
        self.version += 1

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
