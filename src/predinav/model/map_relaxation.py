"""A map that corrects itself: the navigation graph's links as an SE(2) pose graph, relaxed at each
loop closure (``MapRelaxationParams``).

Every place cell is a node whose pose (x, y, heading) is given in the first place cell's frame.
A new place cell starts at its creator's pose composed with the creation link; a recognition
adds a loop edge, the graph is relaxed (``model.posegraph``: SciPy's Gauss-Newton, or GTSAM's
iSAM2) and the chi-square gate tests every loop edge. A closure that fails is taken out of the
pose graph *and* unlinked in the navigation graph, so that neither the poses nor Eq. 3's sums
follow it. The relaxed poses of the place cells connected to the first one are written into the
navigation graph (``NavigationGraph.pose``), where the global estimate, Eq. 3 and recognition's
gate read them.

The poses of a part of the graph not connected to the first place cell (a lost fragment) are
kept relative to its own first node and not published: the map frame cannot place them.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from predinav.model.graph import NavigationGraph
from predinav.model.params import MapRelaxationParams
from predinav.model.posegraph import PoseGraph, RelaxResult, se2_compose, se2_relative

__all__ = ["MapRelaxation", "link_information"]


def link_information(
    params: MapRelaxationParams, spacing: float, n_hd_cells: int, quality: float
) -> np.ndarray:
    """The information matrix (3, 3) of a link made by a grid match of ``quality`` (see
    ``MapRelaxationParams`` for the rule)."""
    q = max(float(quality), params.min_quality) if math.isfinite(quality) else params.min_quality
    sigma_xy = params.sigma_xy * spacing / q
    sigma_h = math.radians(params.sigma_heading_cells * 360.0 / n_hd_cells) / q
    return np.diag([sigma_xy**-2.0, sigma_xy**-2.0, sigma_h**-2.0])


class MapRelaxation:
    """A pose graph kept in step with a navigation graph, one change at a time.

    ``add_created(parent, child)`` after a creation link, ``close_loop(a, b)`` after a
    recognition's link (relaxes and gates; returns whether the closure stays), ``remove_link``
    after an unlink made elsewhere. Place cells made without a link (the first one, a lost
    fragment's) enter with their first link.
    """

    def __init__(
        self,
        graph: NavigationGraph,
        params: MapRelaxationParams | None = None,
        spacing: float = 0.3,
        n_hd_cells: int = 360,
    ) -> None:
        self.params = params or MapRelaxationParams()
        self.graph = graph
        self._default_information = link_information(self.params, spacing, n_hd_cells, 1.0)
        """A link that carries no information of its own (a map saved before links had one)
        counts as made by a perfect match of the module (``spacing`` BU, ``n_hd_cells``)."""
        self._pg = PoseGraph(self.params.relax)
        self._edge_of: dict[tuple[int, int], int] = {}
        """Pose-graph edge id per navigation-graph edge, keyed (min id, max id)."""
        self._root: int | None = None
        self._in_map: set[int] = set()
        """Place cells connected to the root (their poses are published)."""
        self._since_closure = 0.0
        self.relaxations = 0
        """How many times the graph was relaxed."""
        self.rejected: list[tuple[int, int]] = []
        """Every closure (a, b) the gate removed, in order."""
        self.last_result: RelaxResult | None = None

    @classmethod
    def from_graph(
        cls,
        graph: NavigationGraph,
        params: MapRelaxationParams | None = None,
        spacing: float = 0.3,
        n_hd_cells: int = 360,
    ) -> MapRelaxation:
        """A relaxation of an existing graph (a loaded map, or a switch turned on mid-run): the
        graph's own poses where it has them, else the links chained from each part's first
        place cell; relaxed once if it has loop closures (the gate may unlink some)."""
        self = cls(graph, params, spacing, n_hd_cells)
        chained: dict[int, np.ndarray] = {}
        for start in graph.ids:
            if start in chained:
                continue
            chained[start] = np.zeros(3) if graph.pose(start) is None else graph.pose(start)
            queue = deque([start])
            while queue:
                a = queue.popleft()
                for b in graph.neighbours(a):
                    if b not in chained:
                        own = graph.pose(b)
                        chained[b] = (
                            se2_compose(chained[a], graph.edge_pose(a, b)) if own is None else own
                        )
                        queue.append(b)
        for k in graph.ids:
            self._add_node(k, chained[k])
        closures = False
        for a, b, link in graph.links():
            info = self._info(link.information)
            e = self._pg.add_edge(
                a, b, link.pose, information=info, kind="loop" if link.closure else "link"
            )
            self._edge_of[_key(a, b)] = e
            closures = closures or link.closure
        self._recompute_map()
        if closures:
            self._relax()
        else:
            self._publish()
        return self

    # read ------------------------------------------------------------------------------------
    @property
    def pose_graph(self) -> PoseGraph:
        """The pose graph itself (read it; change the map through this class)."""
        return self._pg

    @property
    def root(self) -> int | None:
        """The place cell whose frame is the map frame (the first one)."""
        return self._root

    def in_map(self, cell_id: int) -> bool:
        """Whether the place cell is connected to the root (so has a pose in the map frame)."""
        return cell_id in self._in_map

    def pose(self, cell_id: int) -> np.ndarray | None:
        """The place cell's relaxed pose (x, y, heading) in the map frame, or None."""
        return self._pg.pose(cell_id) if cell_id in self._in_map else None

    def map_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The place cells with a pose in the map frame and their poses: ids (K,), poses (K, 3)."""
        keys = np.asarray(self._pg.keys, dtype=np.int64)
        mask = np.fromiter((k in self._in_map for k in keys.tolist()), bool, keys.size)
        return keys[mask], self._pg.poses[mask]

    @property
    def since_closure(self) -> float:
        """Length (BU) of the creation links made since the last accepted closure: how far the
        agent has dead-reckoned on the map without a correction."""
        return self._since_closure

    # change ----------------------------------------------------------------------------------
    def add_created(self, parent: int, child: int) -> None:
        """A new place cell ``child`` linked from ``parent`` at its creation."""
        self._pick_up(parent)
        link = self.graph.edge(parent, child)
        z = link.pose
        pose = se2_compose(self._pg.pose(parent), z)
        self._add_node(child, pose)
        e = self._pg.add_edge(parent, child, z, information=self._info(link.information))
        self._edge_of[_key(parent, child)] = e
        self._since_closure += float(np.hypot(z[0], z[1]))
        if parent in self._in_map:
            self._in_map.add(child)
            self.graph.set_pose(child, pose)

    def close_loop(self, a: int, b: int) -> bool:
        """The recognition's link between a and b: relax, gate; True if the closure stays (a
        rejected one, and any older one the gate removes now, are unlinked)."""
        self._pick_up(a, b)
        key = _key(a, b)
        old = self._edge_of.pop(key, None)
        if old is not None:
            self._pg.remove_edge(old)
        link = self.graph.edge(a, b)
        joins = (a in self._in_map) != (b in self._in_map)
        e = self._pg.add_loop_closure(a, b, link.pose, information=self._info(link.information))
        self._edge_of[key] = e
        if joins:
            self._recompute_map()
        removed = self._relax()
        accepted = e not in removed
        if accepted:
            self._since_closure = 0.0
        return accepted

    def remove_link(self, a: int, b: int) -> None:
        """The navigation graph's edge a-b was removed: take it out of the pose graph too."""
        e = self._edge_of.pop(_key(a, b), None)
        if e is None:
            return
        was_loop = bool(self._pg.loop[e])
        self._pg.remove_edge(e)
        self._recompute_map()
        if was_loop:
            self._relax()
        else:
            self._publish()

    # internals -------------------------------------------------------------------------------
    def _info(self, info: np.ndarray | None) -> np.ndarray:
        return self._default_information if info is None else info

    def _add_node(self, key: int, pose: np.ndarray) -> None:
        self._pg.add_node(key, pose)
        if self._root is None:
            self._root = key
            self._in_map.add(key)

    def _pick_up(self, *cells: int) -> None:
        """Nodes for place cells that enter the pose graph by this link without having been
        created from a linked one (the first place cell, a lost fragment's first), at the origin
        of a frame of their own; the graph's first place cell always comes first (the map
        frame)."""
        if self._root is None and len(self.graph):
            self._add_node(self.graph.ids[0], np.zeros(3))
        for k in cells:
            if k not in self._pg:
                self._add_node(k, np.zeros(3))

    def _relax(self) -> set[int]:
        """Relax, unlink what the gate removed, publish; the pose-graph edges removed."""
        result = self._pg.relax()
        self.relaxations += 1
        self.last_result = result
        removed: set[int] = set()
        for rej in result.rejected:
            removed.add(rej.edge)
            key = _key(rej.a, rej.b)
            if self._edge_of.get(key) == rej.edge:
                del self._edge_of[key]
                if self.graph.has_edge(rej.a, rej.b):
                    self.graph.unlink(rej.a, rej.b)
            self.rejected.append((rej.a, rej.b))
        if removed:
            self._recompute_map()
        self._publish()
        return removed

    def _recompute_map(self) -> None:
        """The place cells connected to the root, through the navigation graph's edges."""
        if self._root is None:
            return
        seen = {self._root}
        queue = deque([self._root])
        while queue:
            a = queue.popleft()
            for b in self.graph.neighbours(a):
                if b not in seen and b in self._pg:
                    seen.add(b)
                    queue.append(b)
        self._in_map = seen

    def _publish(self) -> None:
        keys = self._pg.keys
        poses = self._pg.poses
        self.graph.set_poses({k: poses[i] for i, k in enumerate(keys) if k in self._in_map})

    def agent_pose(self, cell_id: int, position: np.ndarray, heading: float) -> np.ndarray | None:
        """The agent's pose (3,) in the map frame from its pose in a place cell, or None."""
        p = self.pose(cell_id)
        if p is None:
            return None
        local = np.array([float(position[0]), float(position[1]), float(heading)])
        return se2_compose(p, local)

    def in_frame_of(self, cell_id: int, map_pose: np.ndarray) -> np.ndarray | None:
        """A map-frame pose (3,) seen in a place cell's frame, or None."""
        p = self.pose(cell_id)
        return None if p is None else se2_relative(p, map_pose)


def _key(a: int, b: int) -> tuple[int, int]:
    return (a, b) if a < b else (b, a)
