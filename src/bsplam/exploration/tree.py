"""The Sensor-based Random Tree: nodes (map-frame poses with their LSR) and parent/child links.

Every edge is a straight segment the robot drove, inside the parent's LSR (or the child's), so
the tree is a roadmap of safe paths. LSRs live in their node's frame, so moving the whole tree
(kidnap merging) only moves the node poses. Node ids are indices; queries over all nodes
vectorise on stacked arrays.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numba
import numpy as np

from bsplam.exploration.lsr import HIT, LSR, N_BINS
from bsplam.geometry.se2 import Pose

INITIAL_CAPACITY = 64  # nodes preallocated in the stacked arrays; doubled when full


@dataclass(frozen=True, eq=False)
class Node:
    """A tree node: `pose` (map frame) where the robot stood, its `lsr`, and its parent's id."""

    id: int
    pose: Pose
    parent: int | None
    lsr: LSR


class Tree:
    """The SRT: nodes by id, children lists, and stacked arrays for vectorised LSR queries."""

    def __init__(self) -> None:
        self._nodes: list[Node] = []
        self._children: list[list[int]] = []
        self._xy = np.zeros((INITIAL_CAPACITY, 2))
        self._theta = np.zeros(INITIAL_CAPACITY)
        self._radius = np.zeros((INITIAL_CAPACITY, N_BINS))
        self._ranges = np.zeros((INITIAL_CAPACITY, N_BINS))
        self._hits = np.zeros((INITIAL_CAPACITY, N_BINS))  # range of a return, 0 where none
        self._max_radius = np.zeros(INITIAL_CAPACITY)
        self._abandoned = np.zeros((0, 2))  # map-frame unknowns a close look did not resolve

    # ---------------------------------------------------------------- structure
    def __len__(self) -> int:
        return len(self._nodes)

    @property
    def nodes(self) -> tuple[Node, ...]:
        return tuple(self._nodes)

    def node(self, node_id: int) -> Node:
        return self._nodes[node_id]

    def children(self, node_id: int) -> tuple[int, ...]:
        return tuple(self._children[node_id])

    @property
    def root(self) -> int | None:
        """Id of the node without a parent (None for an empty tree)."""
        for n in self._nodes:
            if n.parent is None:
                return n.id
        return None

    def ancestors(self, node_id: int) -> list[int]:
        """Parent, grandparent, … up to the root."""
        out = []
        p = self._nodes[node_id].parent
        while p is not None:
            out.append(p)
            p = self._nodes[p].parent
        return out

    def path(self, a: int, b: int) -> list[int]:
        """The nodes after `a` on the tree path from node `a` to node `b`: up to their lowest
        common ancestor, then down to `b` (empty when a == b)."""
        up = [a, *self.ancestors(a)]
        down = [b, *self.ancestors(b)]
        common = set(up) & set(down)
        i = next(k for k, n in enumerate(up) if n in common)
        j = down.index(up[i])
        return up[1 : i + 1] + down[:j][::-1]

    def path_lengths(self, a: int) -> np.ndarray:
        """(N,) length [m] of the tree path from node `a` to each node, along the edges."""
        out = np.full(len(self), np.inf)
        out[a] = 0.0
        todo = [a]
        while todo:
            n = todo.pop()
            parent = self._nodes[n].parent
            for m in (*self._children[n], *(() if parent is None else (parent,))):
                if not np.isfinite(out[m]):
                    out[m] = out[n] + float(np.hypot(*(self._xy[m] - self._xy[n])))
                    todo.append(m)
        return out

    def edges(self) -> np.ndarray:
        """(E, 4) map-frame segments parent → child (for drawing)."""
        e = [(*self._xy[n.parent], *self._xy[n.id]) for n in self._nodes if n.parent is not None]
        return np.array(e, dtype=float).reshape(-1, 4)

    @property
    def positions(self) -> np.ndarray:
        """(N, 2) map-frame node positions [m]."""
        return self._xy[: len(self)].copy()

    @property
    def abandoned(self) -> np.ndarray:
        """(A, 2) map-frame points of unknown that exploration gave up on."""
        return self._abandoned.copy()

    def abandon(self, point: np.ndarray) -> None:
        """Give up on the unknown at a map-frame point (e.g. inside an obstacle: never seen)."""
        self._abandoned = np.vstack([self._abandoned, np.asarray(point, dtype=float).reshape(1, 2)])

    def add(self, pose: Pose, lsr: LSR, parent: int | None) -> Node:
        """EXTEND_TREE: append a node with its LSR under `parent` (None: a root)."""
        if parent is None and self.root is not None:
            raise ValueError("the tree already has a root")
        node = Node(len(self._nodes), Pose(*pose), parent, lsr)
        self._store(node)
        if parent is not None:
            self._children[parent].append(node.id)
        return node

    def _store(self, node: Node) -> None:
        """Append `node` (its id must be the next index) to the list and the stacked arrays."""
        i = len(self._nodes)
        if i == len(self._theta):
            self._grow()
        self._nodes.append(node)
        self._children.append([])
        self._xy[i] = (node.pose.x, node.pose.y)
        self._theta[i] = node.pose.theta
        self._radius[i] = node.lsr.radius
        self._ranges[i] = np.where(node.lsr.seen, node.lsr.ranges, 0.0)
        self._hits[i] = np.where(node.lsr.status == HIT, node.lsr.ranges, 0.0)
        self._max_radius[i] = float(node.lsr.ranges.max())

    @staticmethod
    def _from_nodes(nodes: list[Node], abandoned: np.ndarray) -> Tree:
        """A tree of nodes that already carry their ids (0..N-1) and parents."""
        out = Tree()
        out._abandoned = np.asarray(abandoned, dtype=float).reshape(-1, 2).copy()
        for n in nodes:
            out._store(n)
        for n in nodes:
            if n.parent is not None:
                out._children[n.parent].append(n.id)
        return out

    def _grow(self) -> None:
        n = 2 * len(self._theta)
        self._xy = _resized(self._xy, n)
        self._theta = _resized(self._theta, n)
        self._radius = _resized(self._radius, n)
        self._ranges = _resized(self._ranges, n)
        self._hits = _resized(self._hits, n)
        self._max_radius = _resized(self._max_radius, n)

    # ---------------------------------------------------------------- queries
    def _inside(
        self, points: np.ndarray, table: np.ndarray, margin: float, exclude: int
    ) -> np.ndarray:
        """(K, N) mask: point k lies within node n's `table` radius (shrunk by `margin`)."""
        P = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        n = len(self)
        return _inside_kernel(
            P, self._xy[:n], self._theta[:n], table[:n], self._max_radius[:n], margin, exclude
        )

    def lsr_contains(
        self, points: np.ndarray, exclude: int | None = None, margin: float = 0.0
    ) -> np.ndarray:
        """(K,) mask: the point is strictly inside some node's LSR shrunk by `margin` [m]."""
        ex = -1 if exclude is None else exclude
        return self._inside(points, self._radius, margin, ex).any(axis=1)

    def containing(self, point: np.ndarray | tuple[float, float], margin: float = 0.0) -> list[int]:
        """Ids of the nodes whose LSR (shrunk by `margin`) contains the map-frame point."""
        hits = self._inside(np.asarray(point, dtype=float).reshape(1, 2), self._radius, margin, -1)
        return [int(i) for i in np.flatnonzero(hits[0])]

    def seen(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(K,) mask: some node's laser saw free space at the point, `margin` [m] short of the
        obstacle (or of range_max) in that direction."""
        return self._inside(points, self._ranges, margin, -1).any(axis=1)

    def resolved(self, points: np.ndarray, margin: float, depth: float) -> np.ndarray:
        """(K,) mask: some node saw the point as free (`seen` with `margin` [m]) or saw a return
        at most `depth` [m] in front of it along its beam (the point is at a seen wall)."""
        P = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=float)))
        n = len(self)
        return _resolved_kernel(
            P, self._xy[:n], self._theta[:n], self._ranges[:n], self._hits[:n],
            self._max_radius[:n], margin, depth,
        )  # fmt: skip

    def nearest(self, point: np.ndarray | tuple[float, float]) -> tuple[int, float]:
        """(id, distance [m]) of the node nearest to a map-frame point."""
        d = np.hypot(*(self._xy[: len(self)] - np.asarray(point, dtype=float)).T)
        i = int(np.argmin(d))
        return i, float(d[i])

    # ---------------------------------------------------------------- whole-tree operations
    def transformed(self, T: Pose) -> Tree:
        """The same tree with every node pose taken through T (map' = T ⊕ map); LSRs unchanged."""
        moved = [replace(n, pose=T.compose(n.pose)) for n in self._nodes]
        return Tree._from_nodes(moved, T.transform_points(self._abandoned))

    def moved(self, poses: Sequence[Pose], abandoned: np.ndarray) -> Tree:
        """The same tree with node i at `poses[i]` and the abandoned points (K, 2) at `abandoned`:
        a correction that bends the map (loop closure) rather than moving it rigidly."""
        if len(poses) != len(self._nodes) or len(abandoned) != len(self._abandoned):
            raise ValueError("moved: one pose per node and one point per abandoned point")
        nodes = [replace(n, pose=p) for n, p in zip(self._nodes, poses, strict=True)]
        return Tree._from_nodes(nodes, abandoned)

    def rerooted(self, new_root: int) -> Tree:
        """The same nodes with `new_root` as root: parent links reversed along its path to the old
        root (edges are segments, traversable both ways)."""
        parent = [n.parent for n in self._nodes]
        prev, cur = None, new_root
        while cur is not None:
            nxt = parent[cur]
            parent[cur] = prev
            prev, cur = cur, nxt
        return Tree._from_nodes(
            [replace(n, parent=parent[n.id]) for n in self._nodes], self._abandoned
        )

    def merged(self, other: Tree, T: Pose, discard_within: float) -> tuple[Tree, dict[int, int]]:
        """Merge `other` (taken through T into this tree's frame) into a copy of this tree.

        As the paper's merge: a node of `other` closer than `discard_within` [m] to a node of
        this tree is a repetition and is dropped (mapped to that node); a node inside the LSR of a
        node of this tree becomes that node's child (the nearest such owner); any other keeps its
        own (mapped) parent. `other` is first re-rooted at its node nearest its root that is one
        of these two (where the maps overlap): the link to the old tree is then a segment inside
        an old LSR or a repeat, never a jump through unknown space from where the robot was
        dropped. Only with no overlap at all does the root become a child of the nearest node.
        Abandoned unknowns are pooled. Returns the merged tree and the map from `other`'s ids to
        merged ids.
        """
        out = self.transformed(Pose(0.0, 0.0, 0.0))
        n_old = len(out)
        moved = other.transformed(T)
        out._abandoned = np.vstack([out._abandoned, moved._abandoned])
        links = [out._link(n.pose, n_old, discard_within) for n in moved.nodes]
        linked = [i for i in moved._bfs_order() if links[i] is not None]
        root = moved.root
        if linked and root is not None and links[root] is None:
            moved = moved.rerooted(linked[0])
        id_map: dict[int, int] = {}
        for i in moved._bfs_order():
            n = moved.node(i)
            link = links[i]
            if link is not None and link[0]:  # a repeat
                id_map[i] = link[1]
                continue
            if link is not None:
                parent: int | None = link[1]
            elif n.parent is not None:
                parent = id_map[n.parent]
            elif n_old:
                parent = out.nearest((n.pose.x, n.pose.y))[0]
            else:
                parent = None
            id_map[i] = out.add(n.pose, n.lsr, parent).id
        return out, id_map

    def _link(self, pose: Pose, n_old: int, discard_within: float) -> tuple[bool, int] | None:
        """How a node at `pose` joins the first `n_old` nodes: (True, j) repeats node j (nearer
        than `discard_within` [m]), (False, j) lies in node j's LSR (the nearest such), else None."""
        if n_old == 0:
            return None
        xy = np.array([pose.x, pose.y])
        d = np.hypot(*(self._xy[:n_old] - xy).T)
        j = int(np.argmin(d))
        if d[j] < discard_within:
            return True, j
        owners = [o for o in self.containing(xy) if o < n_old]
        if owners:
            return False, min(owners, key=lambda o: float(d[o]))
        return None

    def _bfs_order(self) -> list[int]:
        order, queue = [], [n.id for n in self._nodes if n.parent is None]
        while queue:
            i = queue.pop(0)
            order.append(i)
            queue.extend(self._children[i])
        return order


@numba.njit(cache=True)
def _inside_kernel(P, xy, theta, table, reach, margin, exclude):  # noqa: ANN001, ANN202
    """out[k, n]: point k is within node n's per-bin `table` value (the smaller of the two bins
    bracketing its bearing) minus `margin`; node `exclude` is skipped."""
    K, N = P.shape[0], xy.shape[0]
    nb = table.shape[1]
    width = 2.0 * math.pi / nb
    out = np.zeros((K, N), dtype=np.bool_)
    for n in range(N):
        if n == exclude:
            continue
        for k in range(K):
            dx = P[k, 0] - xy[n, 0]
            dy = P[k, 1] - xy[n, 1]
            rho = math.sqrt(dx * dx + dy * dy)
            if rho >= reach[n]:
                continue
            f = math.floor((math.atan2(dy, dx) - theta[n] + math.pi) / width - 0.5)
            k0 = int(f) % nb
            k1 = (k0 + 1) % nb
            if rho < min(table[n, k0], table[n, k1]) - margin:
                out[k, n] = True
    return out


@numba.njit(cache=True)
def _resolved_kernel(P, xy, theta, ranges, hits, reach, margin, depth):  # noqa: ANN001, ANN202
    """out[k]: some node saw point k free (short of its range by `margin`) or saw a return at
    most `depth` in front of it along the beam; the two bins bracketing the bearing are used."""
    K, N = P.shape[0], xy.shape[0]
    nb = ranges.shape[1]
    width = 2.0 * math.pi / nb
    out = np.zeros(K, dtype=np.bool_)
    for k in range(K):
        for n in range(N):
            dx = P[k, 0] - xy[n, 0]
            dy = P[k, 1] - xy[n, 1]
            rho = math.sqrt(dx * dx + dy * dy)
            if rho >= reach[n] + depth:
                continue
            f = math.floor((math.atan2(dy, dx) - theta[n] + math.pi) / width - 0.5)
            k0 = int(f) % nb
            k1 = (k0 + 1) % nb
            if rho < min(ranges[n, k0], ranges[n, k1]) - margin:
                out[k] = True
                break
            h0, h1 = hits[n, k0], hits[n, k1]
            if (h0 > 0.0 and rho < h0 + depth) or (h1 > 0.0 and rho < h1 + depth):
                out[k] = True
                break
    return out


def _resized(a: np.ndarray, n: int) -> np.ndarray:
    out = np.zeros((n, *a.shape[1:]), dtype=a.dtype)
    out[: len(a)] = a
    return out
