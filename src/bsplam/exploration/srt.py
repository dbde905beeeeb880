"""SRT exploration (Oriolo, Freda et al.'s Sensor-based Random Tree, SRT-Star variant), as the
paper's text, driven one 0.1 s step at a time.

Each iteration at a node q_curr: get its LSR; EXTEND_TREE adds the node (the pipeline then adds
the scan's curves to the curve map); compute the local frontier F; RANDOM_DIR draws θ_rand in a
free arc of F; q_cand is a step of `step_fraction` × the LSR radius in that direction; VALID_CONF
rejects q_cand inside other nodes' LSRs; after `max_attempts` failures, or with no free arc, the
robot goes back to the parent; MOVE_TO drives, input after input from list_U, until q_curr
reaches q_dest. Exploration ends back at the root with no frontier left.

Local frontier F: the paper's arcs of the LSR boundary where the laser saw no obstacle within
range (no-return beams), and, beyond the paper, the directions that look past an occlusion edge
(a range jump) into space no node has seen: with a 4 m laser a room smaller than 4 m entered
from a corridor never shows a no-return beam, so without them it stays half seen. Both lose the
directions whose LSR boundary point lies inside another node's LSR (the paper), or whose
unknown beyond (a probe point) another node has since seen, or seen a wall at.

Also beyond the paper, where it is silent or where the 240° laser needs it (each is a
parameter, so the paper's bare loop can be run for comparison):
- the root is built from two scans half a turn apart (with a laser narrower than 240°, every
  node is: the LSR is a star over the full circle, and a 180° laser's node would not see its
  back half at all), and a new node whose scan shows free, unseen space beside it (outside the
  LSR's ±80° cone) turns to look there first;
- when all K candidates fail VALID_CONF while F is open, K more draws need only keep a metre
  from every node (two close nodes looking down one corridor otherwise block each other);
- then, a door seen from the side (free beams between two nearer returns, too oblique to pass)
  gets a candidate in front of it; then a step toward unknown the free bins look into but no
  frontier direction reaches (behind a door's jambs);
- the unknown a new node was made to reveal and did not (a probe inside a thick obstacle) is
  abandoned, so it never draws the robot again;
- backtracking goes straight to the farthest ancestor whose LSR contains the robot, skipping
  ancestors with nothing left to explore (the segment is inside that ancestor's star-shaped
  LSR, so it is safe), and retraces edges backwards rather than turning around;
- MOVE_TO drives on the pose estimate; a laser guard leaves out of list_U, step by step, any
  forward input that would bring the disc within 2 cm of a return of the current scan, so an
  estimate off by more than the safety margin stops the robot short of the wall instead of
  driving it in (the move then ends as blocked).

After a kidnap merge (`adopt`), the paper goes on "in the leaf nodes of the new structure": the
merged tree's nodes that still have a frontier are gone back to along the tree, nearest first,
once the robot is back at the root, and only then does the exploration end. A blocked backtrack
re-roots the tree at the node left behind (the paper's "node son"); the branch back to the old
root may still hold open nodes, so they too are gone back to, each once.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np
from scipy.spatial import cKDTree

from bsplam.exploration.lsr import (
    BIN_ANGLES,
    BIN_DIRS,
    BIN_WIDTH,
    HIT,
    IDENTITY,
    LSR,
    N_BINS,
    NO_RETURN,
    UNSEEN,
    bin_of,
    bracketing_bins,
    build_lsr,
)
from bsplam.exploration.motion import NO_OBSTACLES, SegmentFollower, control_inputs
from bsplam.exploration.tree import Node, Tree
from bsplam.geometry.se2 import Pose, wrap_angle
from bsplam.scan import Scan
from bsplam.sim.params import STEP_S, LaserParams, RobotParams

UNSEEN_STEPS = 6  # step lengths tried per direction by `toward_unseen`
GAP_SEARCH_BINS = 400  # bins (≈ 140°) searched for the far flank: a door beside the robot is wide
LOOK_TOL = 1e-3  # [rad] a look turn this close to its angle is complete
LOOK_SPARE_STEPS = 10  # steps a look turn may take beyond the full-speed turn time
PROGRESS_EPS = 1e-3  # [m] a MOVE_TO cost decrease smaller than this over a step is no progress


@dataclass(frozen=True)
class SRTParams:
    """SRT-Star parameters (lengths [m], angles [rad])."""

    safety_margin: float = 0.10  # added to the robot radius: pose error (≤ 0.05) + 1 % range noise
    known_radius: float = 0.60  # free disc assumed around a node where the laser did not look
    step_fraction: float = 0.7  # q_cand at this fraction of the LSR radius (the paper's fixed one)
    min_step: float = 0.30  # shorter steps explore nothing new: such directions are not frontier
    max_attempts: int = 20  # K: RANDOM_DIR draws per visit before backtracking
    min_node_distance: float = 0.5  # VALID_CONF also keeps nodes a robot diameter apart
    # beyond the paper: when all K candidates fall in other LSRs while F is open, K more draws
    # need only keep this far from every node. Two nodes close together looking down the same
    # corridor otherwise deadlock: each one's candidates lie in the other's LSR.
    relaxed_retry: bool = True
    relaxed_node_distance: float = 1.0
    # beyond the paper: with no valid candidate left, drive in front of an opening F looks
    # through sideways (a door), `approach_distance` from it, if the disc fits through
    approach_openings: bool = True
    approach_distance: float = 0.7  # two clearances: room to line up with the door
    opening_slack: float = 0.05  # the opening must exceed the disc's clearance width by this
    approach_repeat: float = 0.2  # an approach point this close to a node was already tried
    # beyond the paper: last, step toward unknown that the free bins look into but no frontier
    # direction reaches (e.g. behind a door's jambs): see `toward_unseen`
    approach_unseen: bool = True
    min_arc_bins: int = 3  # a free arc narrower than 3 bins (1°) is beam noise, not a frontier
    shadow_frontiers: bool = True  # beyond the paper: occlusion edges are frontier too
    jump_min: float = 0.5  # range jump that counts as an occlusion edge (a door half-width)
    shadow_window: float = 1.0  # far-side directions within this lateral reach of the edge
    probe_depth: float = 0.3  # how far behind an occluding edge the "seen since?" probe is placed
    range_probe_depth: float = 0.05  # the same beyond range_max for no-return beams
    probe_lateral: float = 0.2  # probe offset behind the occluding edge, across the beams
    seen_margin: float = 0.05  # a probe counts as seen this far short of a node's range
    # ... or as resolved at most this behind a node's return: the wall is there. Less than
    # `probe_depth`, so an occluder does not resolve the probe placed behind it.
    surface_depth: float = 0.15
    # beyond the paper: the unknown a new node was made to reveal and did not is given up on
    # (a probe inside a thick obstacle is never seen), with the probes this close to it
    abandon_radius: float = 0.3
    root_spin: bool = True  # build the root from two scans half a turn apart
    # ... and every node, for a laser narrower than the 240° the look-aside rules were made for
    # (`for_laser`): the SRT's LSR is a star over the full circle, and a 180° laser's node sees
    # nothing of its back half, so the frontier there is never drawn
    node_spin: bool = False
    look_around: bool = True  # turn to look aside at a new node whose scan hints at a side opening
    look_cone: float = math.radians(80.0)  # beyond this bearing the 240° laser's LSR is too thin
    look_angle: float = math.radians(90.0)  # the look turn: the side opening comes into the cone
    arrival_tol: float = 0.05  # q_curr and q_dest coincide within this distance
    blocked_steps: int = 30  # MOVE_TO without progress for 3 s: the target is unreachable
    bumper_steps: int = 3  # consecutive bumper steps that also mean unreachable
    agreement_tol: float = 0.10  # a beam agrees with a node's stored view within this range
    agreement_slope: float = 0.03  # ... plus this × its range: a 0.03 rad heading error [m/m]
    agreement_min: float = 0.5  # below this fraction of agreeing beams, the node does not match
    agreement_min_beams: int = 30  # fewer comparable beams: no verdict
    # beyond the paper: MOVE_TO drives on the pose estimate, and an estimate off by more than
    # `safety_margin` drives the disc into a wall; a forward input whose next `guard_lookahead`
    # of travel brings the disc within `guard_margin` of a laser return of this very scan (robot
    # frame: no pose in it) is left out of list_U for that step: MOVE_TO takes the best entry
    # left, or stands (no progress for `blocked_steps` then ends the move as unreachable). The
    # laser sees 240°: reversing (a backtrack retracing an edge) is not guarded
    laser_guard: bool = True
    guard_margin: float = 0.02
    guard_lookahead: float = 0.05

    @classmethod
    def for_laser(cls, laser: LaserParams) -> SRTParams:
        """The defaults, with `node_spin` for a laser narrower than the default URG's 240°."""
        return cls(node_spin=laser.fov < LaserParams().fov - 1e-6)


@dataclass(frozen=True)
class Frontier:
    """The local frontier F of a node: free bins (node frame) and their arcs as bin runs."""

    bins: np.ndarray  # (K,) bin indices, node frame, ascending
    arcs: tuple[tuple[int, int], ...]  # (first bin, number of bins), wrapping at N_BINS
    probes: np.ndarray  # (K, 2) map-frame points of the unknown each bin looks into

    def __bool__(self) -> bool:
        return len(self.bins) > 0

    def angles(self) -> np.ndarray:
        """Node-frame angles [rad] of the free bins."""
        return BIN_ANGLES[self.bins]

    def probe_at(self, theta: float) -> np.ndarray:
        """The probe of the free bin holding node-frame angle θ."""
        i = int(np.searchsorted(self.bins, bin_of(np.array([theta]))[0]))
        return self.probes[min(i, len(self.bins) - 1)]


@dataclass(frozen=True)
class Decision:
    """What the explorer wants this step: the control (v [m/s], ω [rad/s]) and the events.

    new_node: the node EXTEND_TREE created this step; integrate_scan: this step's scan forms a
    new LSR, so the curve map should take its curves (the paper updates the map at new nodes);
    target: q_dest (map frame); backtracking: moving back to an ancestor; parent_unreachable: the
    node being returned to could not be reached (blocked) or what is seen on arrival does not
    match its stored view (the paper's kidnap sign while backtracking); arrival_agreement: that
    match's fraction of agreeing beams; done: back at the root with no frontier left
    (exploration complete); stuck: exploration abandoned (for explorers that can give up, as
    the frontier baseline; the SRT ends only by `done`).
    """

    v: float
    w: float
    new_node: Node | None = None
    integrate_scan: bool = False
    target: tuple[float, float] | None = None
    backtracking: bool = False
    parent_unreachable: bool = False
    arrival_agreement: float | None = None
    done: bool = False
    stuck: bool = False


class MoveKind(Enum):
    EXPLORE = "explore"  # to a new q_cand: a node is created on arrival
    BACKTRACK = "backtrack"  # to an ancestor
    RETURN = "return"  # to a given node (after `adopt`)


@dataclass
class _Move:
    kind: MoveKind
    goal: tuple[float, float]
    goal_node: int | None  # the node at the goal (None for EXPLORE)
    from_node: int | None  # the node the move started from
    follower: SegmentFollower
    aim: np.ndarray | None = None  # EXPLORE: the unknown the move is meant to reveal
    best_cost: float = math.inf
    idle_steps: int = 0
    bump_steps: int = 0


@dataclass
class _Look:
    """A node being built: the robot turns in place by `angle` and adds a second view."""

    first: Pose
    first_scan: Scan
    parent: int | None
    angle: float  # signed turn to make [rad]
    aim: np.ndarray | None = None  # the unknown the node was made to reveal
    turned: float = 0.0
    last_theta: float = 0.0
    steps: int = 0


# ------------------------------------------------------------------------------- SRT pieces
def local_frontier(tree: Tree, node_id: int, params: SRTParams) -> Frontier:
    """F at a node: its free arcs, less what other nodes' LSRs cover or other views have seen."""
    node = tree.node(node_id)
    k, probes = _open_bins(tree, node.pose, node.lsr, params, node_id, True, True)
    mask = np.zeros(N_BINS, dtype=bool)
    mask[k] = True
    arcs = _runs(mask, params.min_arc_bins)
    keep = np.zeros(N_BINS, dtype=bool)
    for a, n in arcs:
        keep[(a + np.arange(n)) % N_BINS] = True
    kept = keep[k]
    return Frontier(k[kept], arcs, probes[kept])


def open_frontier(
    tree: Tree,
    pose: Pose,
    lsr: LSR,
    params: SRTParams,
    exclude: int | None = None,
    require_step: bool = True,
    lsr_closure: bool = True,
) -> np.ndarray:
    """(N_BINS,) mask of the free bins of an LSR at `pose` (map frame) that the tree has not
    closed: no-return bins (and, with `shadow_frontiers`, bins looking past an occlusion edge)
    whose unknown beyond no node has seen and (with `lsr_closure`, the paper's rule) whose LSR
    boundary point is outside the other nodes' LSRs; with `require_step`, only where the LSR
    allows a step of `min_step`."""
    k, _ = _open_bins(tree, pose, lsr, params, exclude, require_step, lsr_closure)
    mask = np.zeros(N_BINS, dtype=bool)
    mask[k] = True
    return mask


def _open_bins(
    tree: Tree,
    pose: Pose,
    lsr: LSR,
    params: SRTParams,
    exclude: int | None,
    require_step: bool,
    lsr_closure: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """The open bins of `open_frontier` and their map-frame probes (the unknown beyond), less
    the unknown the tree abandoned."""
    cand = lsr.status == NO_RETURN  # the paper: no obstacle within range
    probe = BIN_DIRS * (lsr.range_max + params.range_probe_depth)
    if params.shadow_frontiers:
        s_bins, s_probe = _shadow_bins(lsr, params)
        new = ~cand[s_bins]
        cand[s_bins[new]] = True
        probe[s_bins[new]] = s_probe[new]
    if require_step:
        cand &= lsr.radius >= params.min_step / params.step_fraction
    k = np.flatnonzero(cand)
    if len(k) == 0:
        return k, np.zeros((0, 2))
    f = pose.transform_points(probe[k])
    open_ = ~tree.resolved(f, params.seen_margin, params.surface_depth)
    given_up = tree.abandoned
    if len(given_up):
        open_ &= cKDTree(given_up).query(f)[0] > params.abandon_radius
    if lsr_closure:
        q = pose.transform_points(BIN_DIRS[k] * lsr.radius[k, None])
        open_ &= ~tree.lsr_contains(q, exclude=exclude)
    return k[open_], f[open_]


def _shadow_bins(lsr: LSR, params: SRTParams) -> tuple[np.ndarray, np.ndarray]:
    """Bins looking past an occlusion edge, with the node-frame probe behind the occluder."""
    r, seen = lsr.ranges, lsr.status != UNSEEN
    a = np.flatnonzero(seen & np.roll(seen, -1))
    b = (a + 1) % N_BINS
    jump = np.abs(r[a] - r[b]) > params.jump_min
    a, b = a[jump], b[jump]
    if len(a) == 0:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 2))
    near_is_a = r[a] < r[b]
    near = np.where(near_is_a, a, b)
    side = np.where(near_is_a, 1, -1)  # step from the near bin toward the far side
    r_near = r[near]
    width = np.ceil(np.arcsin(np.minimum(1.0, params.shadow_window / r_near)) / BIN_WIDTH)
    width = width.astype(np.int64)
    j = np.repeat(np.arange(len(near)), width)
    step = np.concatenate([np.arange(1, w + 1) for w in width])
    bins = (near[j] + side[j] * step) % N_BINS
    behind = BIN_ANGLES[near] - side * params.probe_lateral / r_near
    pr = r_near + params.probe_depth
    probes = np.column_stack([pr * np.cos(behind), pr * np.sin(behind)])[j]
    ok = seen[bins]
    return bins[ok], probes[ok]


def _runs(mask: np.ndarray, min_len: int) -> tuple[tuple[int, int], ...]:
    """Circular runs of True in `mask` at least `min_len` long: (first index, length)."""
    if mask.all():
        return ((0, len(mask)),)
    start = int(np.argmin(mask))  # a False: runs never wrap across it
    m = np.roll(mask, -start)
    d = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    firsts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return tuple(
        (int((f + start) % len(mask)), int(e - f))
        for f, e in zip(firsts, ends, strict=True)
        if e - f >= min_len
    )


def random_dir(frontier: Frontier, rng: np.random.Generator) -> float:
    """RANDOM_DIR: θ_rand [rad, node frame] uniform over the free arcs of F."""
    k = frontier.bins[rng.integers(len(frontier.bins))]
    return float(BIN_ANGLES[k] + (rng.random() - 0.5) * BIN_WIDTH)


def candidate(node: Node, theta: float, params: SRTParams) -> np.ndarray:
    """q_cand (map frame): a step of `step_fraction` × the LSR radius at node-frame angle θ."""
    step = params.step_fraction * float(node.lsr.radius_at(np.array([theta]))[0])
    local = np.array([[step * math.cos(theta), step * math.sin(theta)]])
    return node.pose.transform_points(local)[0]


def opening_approaches(tree: Tree, node_id: int, params: SRTParams) -> list[np.ndarray]:
    """Beyond the paper: map-frame points in front of the openings the node sees into the unknown.

    An opening is a run of bins that see farther than both flanking returns by `jump_min` (a
    rise in range, then a fall, as across a door seen from the side), with some of its bins
    free and unseen beyond (`open_frontier` without the step and LSR rules). Its no-return beams
    pass between the flanks but no straight line from the node may clear both with the disc.
    When the disc fits between the flanks, the point `approach_distance` in front of the
    opening's middle, on its normal, is where a node would see straight through; it is returned
    if it lies inside the node's LSR (the move there is safe). Widest openings first.
    """
    node = tree.node(node_id)
    lsr = node.lsr
    r, seen = lsr.ranges, lsr.seen
    unseen_beyond = open_frontier(
        tree, node.pose, lsr, params, exclude=node_id, require_step=False, lsr_closure=False
    )
    pair = np.flatnonzero(seen & np.roll(seen, -1))
    rises = pair[r[(pair + 1) % N_BINS] - r[pair] > params.jump_min]
    out = []
    for i in rises:
        gap = _gap_after(r, seen, int(i), params.jump_min)
        if gap is None:
            continue
        j, bins = gap
        if np.count_nonzero(unseen_beyond[bins]) < params.min_arc_bins:
            continue
        p1, p2 = BIN_DIRS[i] * r[i], BIN_DIRS[j] * r[j]
        width = float(np.hypot(*(p2 - p1)))
        if width < 2.0 * lsr.clearance + params.opening_slack:
            continue
        normal = np.array([p2[1] - p1[1], p1[0] - p2[0]]) / width
        mid = 0.5 * (p1 + p2)
        if normal @ mid < 0.0:
            normal = -normal  # point away from the node, through the opening
        a = mid - params.approach_distance * normal
        if lsr.contains(a, margin=params.arrival_tol)[0]:
            out.append((width, node.pose.transform_points(a[None, :])[0]))
    return [a for _, a in sorted(out, key=lambda t: -t[0])]


def toward_unseen(
    tree: Tree, node_id: int, params: SRTParams
) -> list[tuple[np.ndarray, np.ndarray]]:
    """Beyond the paper: when no frontier direction allows a step, points of the LSR (steps of
    `min_step` up to `step_fraction` × the radius, in every direction) ordered by their distance
    to the unknown that the node's free bins look into; only those at least `min_step` closer
    to it than the node, each with its nearest unknown. The unknown behind a door's jambs, seen
    from in front of the door, is reached through the door this way."""
    node = tree.node(node_id)
    lsr = node.lsr
    _, probes = _open_bins(tree, node.pose, lsr, params, node_id, False, False)
    longest = params.step_fraction * lsr.radius
    ok = longest >= params.min_step
    if len(probes) == 0 or not np.any(ok):
        return []
    frac = np.linspace(0.0, 1.0, UNSEEN_STEPS)
    steps = params.min_step + (longest[ok, None] - params.min_step) * frac[None, :]
    local = (BIN_DIRS[ok][:, None, :] * steps[..., None]).reshape(-1, 2)
    q = node.pose.transform_points(local)
    index = cKDTree(probes)
    d, j = index.query(q)
    here = float(index.query([node.pose.x, node.pose.y])[0])
    order = np.argsort(d, kind="stable")
    return [(q[i], probes[j[i]]) for i in order[d[order] <= here - params.min_step]]


def _gap_after(
    r: np.ndarray, seen: np.ndarray, i: int, jump: float
) -> tuple[int, np.ndarray] | None:
    """After a rise at bin i (near) → i+1 (far): the bin j of the first return nearer than the
    gap by `jump`, within GAP_SEARCH_BINS, and the gap's bins; None if the gap never closes."""
    lowest = math.inf
    for m in range(1, GAP_SEARCH_BINS + 1):
        k = (i + m) % N_BINS
        if not seen[k]:
            return None
        if m > 1 and r[k] < lowest - jump:
            return k, (i + 1 + np.arange(m - 1)) % N_BINS
        lowest = min(lowest, float(r[k]))
    return None


def valid_conf(
    tree: Tree, node_id: int, q: np.ndarray, params: SRTParams, relaxed: bool = False
) -> bool:
    """VALID_CONF: q outside every other node's LSR and at least `min_node_distance` from every
    node; `relaxed`: only at least `relaxed_node_distance` from every node."""
    if relaxed:
        return tree.nearest(q)[1] >= params.relaxed_node_distance
    if tree.lsr_contains(q, exclude=node_id)[0]:
        return False
    return tree.nearest(q)[1] >= params.min_node_distance


def scan_agreement(node: Node, pose: Pose, scan: Scan, params: SRTParams) -> float | None:
    """Fraction of the scan's returns, seen from `pose` (map frame), that agree within
    `agreement_tol` + `agreement_slope` × range with the node's stored view in the same
    direction; None when fewer than `agreement_min_beams` beams fall where the node saw an
    obstacle."""
    pts = pose.transform_points(scan.points())
    local = node.pose.inverse_transform_points(pts)
    rho = np.hypot(local[:, 0], local[:, 1])
    k0, k1 = bracketing_bins(np.arctan2(local[:, 1], local[:, 0]))
    lsr = node.lsr
    ok = (lsr.status[k0] == HIT) & (lsr.status[k1] == HIT)
    if np.count_nonzero(ok) < params.agreement_min_beams:
        return None
    err = np.minimum(np.abs(rho - lsr.ranges[k0]), np.abs(rho - lsr.ranges[k1]))
    tol = params.agreement_tol + params.agreement_slope * rho
    return float(np.mean((err <= tol)[ok]))


# ------------------------------------------------------------------------------- the loop
class SRTExplorer:
    """The SRT exploration loop behind one verb: `step(pose_est, scan) -> Decision`, once per
    0.1 s step. All randomness comes from `rng`."""

    def __init__(
        self,
        robot: RobotParams,
        params: SRTParams,
        rng: np.random.Generator,
        dt: float = STEP_S,
    ) -> None:
        self.robot = robot
        self.params = params
        self.rng = rng
        self.dt = dt
        self.U = control_inputs(robot.v_max, robot.w_max)  # list_U
        self.clearance = robot.radius + params.safety_margin
        self.tree = Tree()
        self.current: int | None = None  # the node the robot is at or last left
        self._move: _Move | None = None
        self._look: _Look | None = None
        self._finished: Decision | None = None
        self._route: list[int] = []  # nodes still to pass on the way to a RETURN move's goal
        self._resume: set[int] = set()  # nodes of an adopted or re-rooted tree to go back to
        self._returned: set[int] = set()  # nodes already gone back to (once each)
        self._old_nodes = 0  # ids below this were in the tree when it was adopted or re-rooted
        self._guarded = NO_OBSTACLES  # this step's returns the laser guard weighs (robot frame)

    # ------------------------------------------------------------------ public
    @property
    def complete(self) -> bool:
        """True once the exploration ended by itself (back at the root, no frontier left)."""
        return self._finished is not None and self._finished.done

    @property
    def target(self) -> tuple[float, float] | None:
        return None if self._move is None else self._move.goal

    def reset(self) -> None:
        """Forget the tree: the next step starts a new root where the robot stands."""
        self.tree = Tree()
        self.current = None
        self._move = None
        self._look = None
        self._finished = None
        self._route = []
        self._resume = set()
        self._returned = set()
        self._old_nodes = 0

    def adopt(self, tree: Tree, node_id: int, pose: Pose) -> None:
        """Continue on `tree` (e.g. a merged one) from node `node_id`: the robot first drives
        straight to it, which is safe when its position lies in that node's LSR.

        The paper: "the exploration will continue in the leaf nodes of the new structure". A
        merged tree holds two depth-first searches cut short, the one the kidnap interrupted and
        the one the merge ended, so it has open nodes off the branch back to the root. Each node
        of `tree` is therefore gone back to once, nearest first, if it still has a frontier (or a
        fallback goal), whenever the robot is at one of its nodes with nothing left to do there
        (`_plan`); the exploration ends back at the root when none has."""
        self.tree = tree
        self.current = node_id
        self._finished = None
        self._look = None
        self._resume = set(range(len(tree))) - {node_id}
        self._returned = set()
        self._old_nodes = len(tree)
        self._route = []
        self._start_move(MoveKind.RETURN, node_id, node_id, pose)

    def carry(self, tree: Tree, moved: Callable[[Pose], Pose]) -> None:
        """Continue on `tree`, the same tree with its nodes moved (a loop closure bent the map),
        with the goal of the move under way and a look turn's first pose moved by `moved` (the
        robot's own correction): a goal node is now where `tree` has it."""
        if len(tree) != len(self.tree):
            raise ValueError("carry: the tree must have the same nodes")
        self.tree = tree
        move = self._move
        if move is not None:
            if move.goal_node is None:
                goal = moved(Pose(*move.goal, 0.0))
            else:
                goal = tree.node(move.goal_node).pose
            if move.kind is MoveKind.EXPLORE and move.from_node is not None:
                start = tree.node(move.from_node).pose  # as `_start_move` has it
            else:
                start = moved(Pose(*move.follower.start, 0.0))
            move.goal = (goal.x, goal.y)
            move.follower = SegmentFollower(
                (start.x, start.y), move.goal, self.U, self.dt, move.follower.reverse
            )
            move.best_cost = math.inf
        if self._look is not None:
            self._look.first = moved(self._look.first)

    def step(self, pose: Pose, scan: Scan, bumper: bool = False) -> Decision:
        """One 0.1 s step from the pose estimate (map frame), this step's scan and the bumper."""
        if self._finished is not None:
            return self._finished
        self._guarded = self._guard_returns(scan)
        if self._look is not None:
            return self._continue_look(pose, scan)
        if self.current is None and self._move is None:
            return self._begin_node(pose, scan, None)
        move = self._move
        assert move is not None
        if move.follower.remaining(pose) <= self.params.arrival_tol:
            return self._arrive(pose, scan)
        v, w, cost = self._command(move.follower, pose)
        if self._blocked(move, cost, bumper):
            return self._unreachable(pose, scan)
        return Decision(v, w, target=move.goal, backtracking=move.kind is MoveKind.BACKTRACK)

    def _guard_returns(self, scan: Scan) -> np.ndarray:
        """The returns of `scan` (robot frame) near enough for the laser guard to weigh."""
        p = self.params
        if not p.laser_guard:
            return NO_OBSTACLES
        P = scan.points()
        reach = self.robot.radius + p.guard_margin + self.robot.v_max * self.dt + p.guard_lookahead
        return P[np.hypot(P[:, 0], P[:, 1]) < reach]

    def _command(self, follower: SegmentFollower, pose: Pose) -> tuple[float, float, float]:
        """MOVE_TO's input for this step, among the entries the laser guard admits."""
        p = self.params
        return follower.command(
            pose, self._guarded, self.robot.radius + p.guard_margin, p.guard_lookahead
        )

    # ------------------------------------------------------------------ internals
    def _new_lsr(self, views: list[tuple[Pose, Scan]]) -> LSR:
        return build_lsr(views, self.clearance, self.params.known_radius)

    def _begin_node(
        self, pose: Pose, scan: Scan, parent: int | None, aim: np.ndarray | None = None
    ) -> Decision:
        """EXTEND_TREE at the robot's pose: at once from this scan, or after a look turn (the
        root turns half a turn with `root_spin`, every node with `node_spin`; other nodes turn
        aside with `look_around` when their scan hints at an opening outside the LSR's cone)."""
        single = self._new_lsr([(IDENTITY, scan)])
        if parent is None:
            angle = math.pi if self.params.root_spin else 0.0
        elif self.params.node_spin:
            angle = math.copysign(math.pi, self._look_angle(pose, single) or 1.0)
        else:
            angle = self._look_angle(pose, single)
        if angle == 0.0:
            return self._made(self.tree.add(pose, single, parent), aim, pose)
        self._move = None
        self._look = _Look(pose, scan, parent, angle, aim, 0.0, pose.theta)
        return Decision(0.0, math.copysign(self.robot.w_max, angle), integrate_scan=True)

    def _look_angle(self, pose: Pose, lsr: LSR) -> float:
        """Signed look turn [rad]: `look_angle` toward the one side with an arc's worth of free
        bins unseen beyond, past `look_cone`, half a turn when both sides have one, else 0."""
        if not self.params.look_around:
            return 0.0
        p = self.params
        aside = open_frontier(self.tree, pose, lsr, p, require_step=False, lsr_closure=False)
        aside &= np.abs(BIN_ANGLES) >= p.look_cone
        left = int(np.count_nonzero(aside & (BIN_ANGLES > 0.0)))
        right = int(np.count_nonzero(aside & (BIN_ANGLES < 0.0)))
        sides = (left >= p.min_arc_bins, right >= p.min_arc_bins)
        if sides == (True, True):  # both sides: half a turn brings the full circle into view
            return math.pi if left >= right else -math.pi
        if sides == (False, False):
            return 0.0
        return p.look_angle if sides[0] else -p.look_angle

    def _continue_look(self, pose: Pose, scan: Scan) -> Decision:
        lk = self._look
        assert lk is not None
        lk.turned += float(wrap_angle(pose.theta - lk.last_theta))
        lk.last_theta = pose.theta
        lk.steps += 1
        remaining = abs(lk.angle) - math.copysign(1.0, lk.angle) * lk.turned
        budget = abs(lk.angle) / (self.robot.w_max * self.dt) + LOOK_SPARE_STEPS
        if remaining > LOOK_TOL and lk.steps < budget:  # (a stalled heading estimate ends it)
            w = math.copysign(min(self.robot.w_max, remaining / self.dt), lk.angle)
            return Decision(0.0, w)
        views = [(IDENTITY, lk.first_scan), (lk.first.between(pose), scan)]
        self._look = None
        return self._made(self.tree.add(lk.first, self._new_lsr(views), lk.parent), lk.aim, pose)

    def _made(self, node: Node, aim: np.ndarray | None, pose: Pose) -> Decision:
        """A node is in the tree: give up on the unknown it was made to reveal if it did not
        (inside an obstacle, or out of sight from anywhere reachable), then plan from it."""
        self.current = node.id
        if aim is not None and not self._resolved(aim):
            self.tree.abandon(aim)
        return _with(self._plan(pose), new_node=node, integrate_scan=True)

    def _resolved(self, point: np.ndarray) -> bool:
        p = self.params
        return bool(self.tree.resolved(point, p.seen_margin, p.surface_depth)[0])

    def _arrive(self, pose: Pose, scan: Scan) -> Decision:
        move = self._move
        assert move is not None
        if move.kind is MoveKind.EXPLORE:
            return self._begin_node(pose, scan, move.from_node, move.aim)
        assert move.goal_node is not None
        self.current = move.goal_node
        agreement = scan_agreement(self.tree.node(move.goal_node), pose, scan, self.params)
        mismatch = agreement is not None and agreement < self.params.agreement_min
        then = self._next_leg(pose) if self._route else self._plan(pose)
        return _with(then, parent_unreachable=mismatch, arrival_agreement=agreement)

    def _blocked(self, move: _Move, cost: float, bumper: bool) -> bool:
        """No MOVE_TO progress (cost `cost` now) for `blocked_steps`, or the bumper held."""
        if cost < move.best_cost - PROGRESS_EPS:
            move.best_cost, move.idle_steps = cost, 0
        else:
            move.idle_steps += 1
        move.bump_steps = move.bump_steps + 1 if bumper else 0
        p = self.params
        return move.idle_steps >= p.blocked_steps or move.bump_steps >= p.bumper_steps

    def _unreachable(self, pose: Pose, scan: Scan) -> Decision:
        """MOVE_TO cannot reach q_dest. Going forward to a q_cand: a node is made where the robot
        stands (it drove there along the node's segment). Going back: the paper's kidnap sign;
        the tree is re-rooted at the node left behind (the paper's "node son"), and the robot
        goes on from a new node where it stands, child of that new root."""
        move = self._move
        assert move is not None
        if move.kind is MoveKind.EXPLORE:
            return self._begin_node(pose, scan, move.from_node, move.aim)
        anchor = move.from_node if move.from_node is not None else move.goal_node
        assert anchor is not None
        self.tree = self.tree.rerooted(anchor)
        self._route = []
        # the branch back to the old root may still have open nodes: each is gone back to once,
        # as after a merge (a route through the blocked edge may now pass)
        self._resume = set(range(len(self.tree))) - {anchor} - self._returned
        self._old_nodes = len(self.tree)
        return _with(self._begin_node(pose, scan, anchor), parent_unreachable=True)

    def _plan(self, pose: Pose) -> Decision:
        """At node `current`: draw up to K candidates in F; else backtrack; at the root, done."""
        c = self.current
        assert c is not None
        self._resume.discard(c)
        frontier = local_frontier(self.tree, c, self.params)
        if frontier:
            node = self.tree.node(c)
            rounds = (False, True) if self.params.relaxed_retry else (False,)
            for relaxed in rounds:
                for _ in range(self.params.max_attempts):
                    theta = random_dir(frontier, self.rng)
                    q = candidate(node, theta, self.params)
                    if valid_conf(self.tree, c, q, self.params, relaxed):
                        aim = frontier.probe_at(theta)
                        return self._start_move(MoveKind.EXPLORE, None, c, pose, q, aim)
        fallback = next(self._fallback_goals(c), None)
        if fallback is not None:
            return self._start_move(MoveKind.EXPLORE, None, c, pose, *fallback)
        target = self._backtrack_target(c, pose)
        # at a node of an adopted or re-rooted tree, the nearest node of it with something left
        # to do comes before the rest of the way back: its ancestors are such nodes too, each
        # looked at once (going back to the root first crossed the map for each of them: a lirmm
        # run kidnapped at step 5867 ran out of its 30 000 steps); the nodes made since, like
        # any SRT's, are backtracked through
        if target is None or c < self._old_nodes:
            resume = self._next_resume(c)
            if resume is not None:
                self._route = self.tree.path(c, resume)
                return self._next_leg(pose)
        if target is None:
            self._move = None
            self._finished = Decision(0.0, 0.0, done=True)
            return self._finished
        return self._start_move(MoveKind.BACKTRACK, target, c, pose)

    def _fallback_goals(self, c: int) -> Iterator[tuple[np.ndarray, np.ndarray | None]]:
        """Beyond the paper, after the random candidates: in front of a door seen from the side,
        then toward unknown no frontier direction reaches; each with the unknown it aims at."""
        p = self.params
        if p.approach_openings:
            for q in opening_approaches(self.tree, c, p):
                if self.tree.nearest(q)[1] >= p.approach_repeat:
                    yield q, None
        if p.approach_unseen:
            for q, aim in toward_unseen(self.tree, c, p):
                if self.tree.nearest(q)[1] >= p.min_node_distance:
                    yield q, aim

    def _next_resume(self, c: int) -> int | None:
        """The node of an adopted or re-rooted tree nearest to node `c` along the tree (the way
        the robot goes there), not gone back to yet, with something left to do (each is looked
        at once, and none is `c`, the node planned at); None when none is."""
        along = self.tree.path_lengths(c)
        while self._resume:
            ids = np.array(sorted(self._resume))
            n = int(ids[int(np.argmin(along[ids]))])
            self._resume.discard(n)
            self._returned.add(n)
            if not self._idle(n):
                return n
        return None

    def _next_leg(self, pose: Pose) -> Decision:
        """RETURN to the farthest node of the route whose LSR holds the robot (a straight,
        safe segment in a star-shaped LSR), else to the route's next node (a tree edge)."""
        inside = set(self.tree.containing((pose.x, pose.y), margin=self.params.arrival_tol))
        k = max((i for i, n in enumerate(self._route) if n in inside), default=0)
        goal, self._route = self._route[k], self._route[k + 1 :]
        return self._start_move(MoveKind.RETURN, goal, self.current, pose)

    def _idle(self, c: int) -> bool:
        """Nothing left to do at node c: no frontier and no fallback goal."""
        if local_frontier(self.tree, c, self.params):
            return False
        return next(self._fallback_goals(c), None) is None

    def _backtrack_target(self, c: int, pose: Pose) -> int | None:
        """The parent, or the farthest ancestor reached through ancestors that each contain the
        robot in their LSR and whose skipped predecessors have nothing left to do. None at the
        root."""
        chain = self.tree.ancestors(c)
        if not chain:
            return None
        inside = set(self.tree.containing((pose.x, pose.y), margin=self.params.arrival_tol))
        target = chain[0]
        for skipped, a in zip(chain, chain[1:]):
            if a not in inside or not self._idle(skipped):
                break
            target = a
        return target

    def _start_move(
        self,
        kind: MoveKind,
        goal_node: int | None,
        from_node: int | None,
        pose: Pose,
        goal: np.ndarray | None = None,
        aim: np.ndarray | None = None,
    ) -> Decision:
        if goal is None:
            assert goal_node is not None
            g = self.tree.node(goal_node).pose
            goal = np.array([g.x, g.y])
        start = (pose.x, pose.y)
        if kind is MoveKind.EXPLORE and from_node is not None:
            s = self.tree.node(from_node).pose
            start = (s.x, s.y)
        heading = math.atan2(goal[1] - start[1], goal[0] - start[0])
        reverse = (
            kind is not MoveKind.EXPLORE and abs(wrap_angle(pose.theta - heading)) > math.pi / 2
        )
        follower = SegmentFollower(
            start, (float(goal[0]), float(goal[1])), self.U, self.dt, reverse
        )
        self._move = _Move(
            kind, (float(goal[0]), float(goal[1])), goal_node, from_node, follower, aim
        )
        if follower.remaining(pose) <= self.params.arrival_tol:
            v, w = 0.0, 0.0
        else:
            v, w, _ = self._command(follower, pose)
        return Decision(v, w, target=self._move.goal, backtracking=kind is MoveKind.BACKTRACK)


def _with(d: Decision, **changes: object) -> Decision:
    return replace(d, **changes)
