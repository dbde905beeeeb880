"""The curve map: B-spline curves in the map frame, a spatial index over them, and `integrate`.

- Index: every curve sampled every `MAP_SPACING_M`, all samples mapped back to their curve and
  bucketed in a grid (`point_grid`) around the queries: a gated query (association) scans a few
  cells, an unbounded one goes to a KD-tree. Rebuilt lazily after a change.
- `integrate(observed)`: observed curves already in the map frame (at the corrected pose) are
  associated with tight thresholds, the end test lenient. A matched observation extends its map
  curve: both curves are sampled, the observation's samples are ordered along the map curve by
  their projection (by their own arc length past its ends, while they keep its direction), and one
  cubic is fitted to the union, the map curve weighted by the observations it already holds; the
  last `END_REDRAW_M` of a cut end the observation runs past is redrawn from the observation (a
  cut end is one far view's least determined stretch: frozen at the curve's weight, each extension
  of a curved wall added its end effect, a hook the pose then followed), though it still vetoes
  a union that misses it. A real end of either curve ends the union: the other's samples beyond
  it are dropped (so a distant view that rounded a corner is cut back when a closer one sees the
  corner). An unmatched observation is added. Map curves that come to overlap (one wall grown
  from both sides, or bridged by an observation) pass the merge test and are merged the same way:
  one wall, one curve.
- End flags on extension: where one curve reaches past the other by more than `end_merge_tol_m`,
  the outer one's flag holds (a real end the map thought a cut, or a cut now seen to continue);
  where both end together, the end is real if either saw it real.
- Range (when `integrate` is told the viewpoint): a small heading error shifts a wall seen at range
  r by r × `VIEW_HEADING_TOL` across itself, beyond `FAR_VIEW_M` (6 m) more than the union
  tolerates. Such a sample's σ is scaled by its range scale r / `FAR_VIEW_M` (`range_scale`), and a
  map curve keeps the scale of its best-placed view. An observation that matches nothing at the
  gate (or whose union is refused) is tried again at the gate widened by the larger scale (its
  own farthest, or a nearby map curve's) × `UNION_MAX_RMS_M`: a far view of a mapped wall then
  folds in at its small weight (it neither extends nor redraws a closer view's curve), and a
  closer view redraws a wall drawn from far, instead of either drawing the wall again beside
  itself.
- Closed curves are not represented: a pillar seen from all sides stays two or more curves that
  overlap at their ends.
Curves are immutable values: a curve the map did not change is the very same object afterwards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import NamedTuple

import numba
import numpy as np
from scipy.spatial import cKDTree

from bsplam.geometry.curve import Curve
from bsplam.geometry.point_grid import PointGrid
from bsplam.mapping.association import (
    MAP_SPACING_M,
    AssociationParams,
    CurveSamples,
    Match,
    ObservedSamples,
    Projection,
    match_pair,
    overlap_test,
    polyline_projection,
    sample_observed,
    tolerances,
)
from bsplam.mapping.fitting import DEGREE, KNOT_SPACING_M, fit_spline, spline_points

UNION_SIGMA_M = (
    0.02  # [m] nominal std of a curve sample in a union fit: two views of one wall after
)
# localization disagree by ~1-2 cm; knots are only added where the union misfits by 2× that
UNION_MAX_RMS_M = 3.0 * UNION_SIGMA_M  # [m] a union missing its samples by more is refused
END_SIGMA_FRACTION = 0.2  # a real end sample weighs 5× more: corners and wall ends stay put
EXTEND_MAX_TURN = math.radians(30.0)  # [rad] past a map curve's end, an observation extends it
# while its direction stays this close to the curve's end direction (a corner turns ≥ 40°)
END_REDRAW_M = 0.5  # [m] a cut end's stretch an observation running past it redraws (about the
# span of a cubic's end effect at KNOT_SPACING_M)
END_OVERRULE_M = 0.3  # [m] a curve running on straight (within EXTEND_MAX_TURN) this far past the
# other's real end shows that end false (a wall end seen past a grazing, distant view): it extends
# the union there; a shorter run past it is the rounding of a corner or noise and is cut back
VIEW_HEADING_TOL = 0.01  # [rad] heading error a localized view may carry: it shifts a wall seen at
# range r by up to r × this across itself
FAR_VIEW_M = UNION_MAX_RMS_M / VIEW_HEADING_TOL  # [m] (6 m) beyond this range that shift alone can
# push a view of a mapped wall out of its union: a sample seen from r > this carries the σ of the
# union scaled by r / FAR_VIEW_M (its range scale), and its gate widens by r × VIEW_HEADING_TOL
# (the Freiburg clinic's 81.9 m SICK drew a hall's wall as a fan of 325 copies from 40-55 m views)
NEAREST_CELL = 0.25  # [m] grid cell of the index's nearest-sample queries: 5 samples per cell along
# a wall; a 0.55 m association gate scans at most 7 × 7 cells


@dataclass(frozen=True)
class MapParams:
    """Association thresholds for integration (after correction) and for merging map curves."""

    integrate: AssociationParams = field(  # after correction: within a few cm of the map; a
        # wall's other face is another curve (seen from the other side: `same_side`)
        default_factory=lambda: AssociationParams(
            gate_m=0.2, max_mean_distance_m=0.08, strict_ends=False
        )
    )
    merge: AssociationParams = field(  # two map curves of one wall coincide to ~noise
        default_factory=lambda: AssociationParams(
            gate_m=0.15, max_mean_distance_m=0.06, min_overlap_m=0.2, strict_ends=False
        )
    )
    max_weight: float = 20.0  # observations a map curve counts at most: old maps still adapt
    end_merge_tol_m: float = 0.1  # [m] ends closer than this along the curve end together
    knot_spacing_m: float = KNOT_SPACING_M


class NearestOnMap(NamedTuple):
    """For K query points: id of the nearest map curve (-1 beyond the gate), the closest point on it
    (K, 2), the distance [m] (inf beyond the gate) and the curve's unit left normal there (K, 2)."""

    curve_id: np.ndarray
    foot: np.ndarray
    distance: np.ndarray
    normal: np.ndarray


class _Entry(NamedTuple):
    curve: Curve
    samples: CurveSamples
    weight: float  # observations folded in (capped)
    scale: float = 1.0  # range scale of its best-placed view (`range_scale`): its samples' σ × this


class _Index:
    """All map curves' samples, bucketed for nearest queries; `slot` k is the k-th curve of `ids`."""

    def __init__(self, ids: list[int], samples: list[CurveSamples], max_scale: float) -> None:
        self.ids = np.array(ids, dtype=np.int64)
        self.max_scale = max_scale  # the largest range scale of the curves (`_Entry.scale`)
        counts = [len(c.points) for c in samples]
        self.points = np.concatenate([c.points for c in samples])
        t = np.concatenate([c.tangents for c in samples])
        self.normals = np.column_stack([-t[:, 1], t[:, 0]])  # unit left normals of the samples
        self.s = np.concatenate([c.s for c in samples])
        self.slot = np.repeat(np.arange(len(samples)), counts)
        ends = np.cumsum(counts)
        self.first = np.zeros(len(self.points), dtype=bool)
        self.last = np.zeros(len(self.points), dtype=bool)
        self.first[ends - np.array(counts)] = True
        self.last[ends - 1] = True
        self._grid = PointGrid(self.points, NEAREST_CELL)
        # per slot, what the end test reads: length [m], end points (2, 2), real-end flags (2,)
        self.length = np.array([c.s[-1] for c in samples])
        self.ends = np.array([c.curve.endpoints for c in samples])
        self.real = np.array([(c.curve.start_is_end, c.curve.end_is_end) for c in samples])

    @cached_property
    def tree(self) -> cKDTree:
        """The samples' KD-tree, for unbounded and ball queries."""
        return cKDTree(self.points)

    def project(self, points: np.ndarray, max_distance: float) -> Projection:
        """Closest point on the nearest curve for each point; slot -1 where none within reach."""
        P = np.atleast_2d(np.asarray(points, float))
        reach = max_distance + MAP_SPACING_M  # the nearest sample of a foot within max_distance
        # gated: the grid (a KD-tree query costs ~60 µs of overhead alone); unbounded: the tree
        j = self._grid.nearest(P, reach) if math.isfinite(reach) else self.tree.query(P)[1]
        return Projection(
            *_gated_projection(
                np.ascontiguousarray(P),
                j,
                self.points,
                self.s,
                self.first,
                self.last,
                self.slot,
                max_distance,
            )
        )

    def curves_near(self, points: np.ndarray, radius: float) -> set[int]:
        """Ids of the curves with a sample within `radius` [m] of any of the points."""
        hits = self.tree.query_ball_point(np.atleast_2d(points), radius)
        slots = {int(self.slot[k]) for row in hits for k in row}
        return {int(self.ids[k]) for k in slots}


@numba.njit(cache=True)
def _gated_projection(P, j, pts, s, first, last, slot_of, max_distance):  # noqa: ANN001,ANN202
    """`Projection` fields of the points P (K, 2) on the polylines from their nearest samples j
    (-1: none within reach): slot -1, distance inf and not clamped where the foot is farther than
    `max_distance` [m] or there is no sample (compiled: as numpy, eight calls)."""
    jj = np.maximum(j, 0)
    out_s, foot, dist, tan, clamped = polyline_projection(P, jj, pts, s, first, last)
    slot = np.empty(len(j), dtype=np.int64)
    for k in range(len(j)):
        if j[k] >= 0 and dist[k] <= max_distance:
            slot[k] = slot_of[jj[k]]
        else:
            slot[k] = -1
            dist[k] = np.inf
            clamped[k] = False
    return slot, out_s, foot, dist, tan, clamped


@numba.njit(cache=True)
def _match_all(
    bounds,
    obs_s,
    obs_t,
    obs_points,
    obs_real,
    proj,
    map_length,
    map_ends,
    map_real,
    tol,
    flags,
):  # noqa: ANN001,ANN202
    """`overlap_test` of each observed curve (samples bounds[i]:bounds[i + 1], real-end flags
    obs_real[i]) against each map curve (slot) some of its samples are nearest to, slots
    ascending; the matches as (observed, slot, reversed) (M, 3), (mean, max distance, overlap on
    observed, on map) (M, 4), their points (observed, map, map normals) in rows rows[k]:rows[k + 1]
    and end pairs in end_rows[k]:end_rows[k + 1] (compiled: as Python, ~25 µs a candidate)."""
    slot, proj_s, foot, dist, tangent, clamped = proj
    n = len(obs_s)
    info = np.empty((n, 3), dtype=np.int64)
    lengths = np.empty((n, 4))
    pts = np.empty((3, n, 2))
    ends = np.empty((2 * n, 2, 2))
    rows = np.zeros(n + 1, dtype=np.int64)
    end_rows = np.zeros(n + 1, dtype=np.int64)
    seen = np.zeros(len(map_length), dtype=np.bool_)
    m = 0
    for i in range(len(bounds) - 1):
        r0, r1 = bounds[i], bounds[i + 1]
        seen[:] = False
        for k in range(r0, r1):
            if slot[k] >= 0:
                seen[slot[k]] = True
        for sl in range(len(seen)):
            if not seen[sl]:
                continue
            a, rev, mean_d, max_d, length_obs, length_map, pairs, op, mp, mn = overlap_test(
                obs_s[r0:r1],
                obs_t[r0:r1],
                obs_points[r0:r1],
                obs_real[i],
                proj_s[r0:r1],
                foot[r0:r1],
                dist[r0:r1],
                tangent[r0:r1],
                clamped[r0:r1],
                slot[r0:r1] == sl,
                map_length[sl],
                map_ends[sl],
                map_real[sl],
                tol,
                flags,
            )
            if a < 0:
                continue
            info[m, 0], info[m, 1], info[m, 2] = i, sl, rev
            lengths[m, 0], lengths[m, 1] = mean_d, max_d
            lengths[m, 2], lengths[m, 3] = length_obs, length_map
            q, e = rows[m], end_rows[m]
            pts[0, q : q + len(op)] = op
            pts[1, q : q + len(op)] = mp
            pts[2, q : q + len(op)] = mn
            ends[e : e + len(pairs)] = pairs
            rows[m + 1], end_rows[m + 1] = q + len(op), e + len(pairs)
            m += 1
    q, e = rows[m], end_rows[m]
    return (
        info[:m],
        lengths[:m],
        pts[0, :q],
        pts[1, :q],
        pts[2, :q],
        rows[: m + 1],
        ends[:e],
        end_rows[: m + 1],
    )


class CurveMap:
    """B-spline curves in the map frame with a spatial index; `integrate` grows it."""

    def __init__(self, params: MapParams | None = None) -> None:
        self.params = MapParams() if params is None else params
        self._entries: dict[int, _Entry] = {}
        self._next_id = 0
        self._index: _Index | None = None
        self._curves: tuple[Curve, ...] | None = None

    @classmethod
    def of(cls, curves: Sequence[Curve], params: MapParams | None = None) -> CurveMap:
        """A map holding exactly `curves`, as they are (no association, no merging): a map read
        back from a `curves.json`, or a saved state to localize against."""
        m = cls(params)
        for c in curves:
            m._add(CurveSamples.of(c), 1.0)
        return m

    # -- reading ----------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._entries)

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(self._entries)

    @property
    def curves(self) -> tuple[Curve, ...]:
        """The map curves, in the order of `ids` (the same objects until the map changes them)."""
        if self._curves is None:
            self._curves = tuple(e.curve for e in self._entries.values())
        return self._curves

    def curve(self, curve_id: int) -> Curve:
        return self._entries[curve_id].curve

    def _get_index(self) -> _Index | None:
        if self._index is None and self._entries:
            ids = list(self._entries)
            entries = [self._entries[i] for i in ids]
            self._index = _Index(ids, [e.samples for e in entries], max(e.scale for e in entries))
        return self._index

    # -- queries ----------------------------------------------------------------------------
    def associate(
        self, observed: Sequence[Curve], params: AssociationParams | None = None
    ) -> list[Match]:
        """Matches of `observed` curves (map frame) with map curves (module doc of association).

        Each observed sample belongs to its nearest map curve; an observed curve may match several
        map curves along its length (pieces of one wall), each match with its corresponding points."""
        p = AssociationParams() if params is None else params
        index = self._get_index()
        if index is None or not observed:
            return []
        bounds, obs_s, points, obs_t = sample_observed(observed, p.spacing_m)
        proj = index.project(points, p.gate_m)
        info, lengths, obs_pts, map_pts, map_nrm, rows, ends, end_rows = _match_all(
            bounds,
            obs_s,
            obs_t,
            points,
            np.array([(c.start_is_end, c.end_is_end) for c in observed]),
            proj,
            index.length,
            index.ends,
            index.real,
            *tolerances(p),
        )
        ids, rows, end_rows = index.ids.tolist(), rows.tolist(), end_rows.tolist()
        return [
            Match(i, ids[slot], obs_pts[a:b], map_pts[a:b], map_nrm[a:b], ends[c:d], *v, bool(rev))
            for (i, slot, rev), v, a, b, c, d in zip(
                info.tolist(), lengths.tolist(), rows, rows[1:], end_rows, end_rows[1:]
            )
        ]

    def nearest(self, points: np.ndarray, max_distance: float = math.inf) -> NearestOnMap:
        """The closest map-curve point to each (K, 2) point within `max_distance` [m]."""
        P = np.atleast_2d(np.asarray(points, float))
        index = self._get_index()
        if index is None:
            z = np.zeros((len(P), 2))
            return NearestOnMap(np.full(len(P), -1), z, np.full(len(P), np.inf), z.copy())
        pr = index.project(P, max_distance)
        hit = pr.slot >= 0
        ids = np.where(hit, index.ids[np.where(hit, pr.slot, 0)], -1)
        normal = np.column_stack([-pr.tangent[:, 1], pr.tangent[:, 0]])
        return NearestOnMap(ids, pr.foot, pr.distance, normal)

    # -- growing ----------------------------------------------------------------------------
    def samples_within(
        self, center: tuple[float, float], radius: float
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
        """The map curves' samples within `radius` [m] of `center` (x, y): per sample its curve's
        id (K,), point (K, 2) and unit left normal (K, 2); and the samples' spacing [m]."""
        index = self._get_index()
        if index is None:
            return np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)), MAP_SPACING_M
        ball = index.tree.query_ball_point(np.asarray(center, float), radius, return_sorted=False)
        k = np.asarray(ball, np.int64)
        return index.ids[index.slot[k]], index.points[k], index.normals[k], MAP_SPACING_M

    def remove(self, curve_ids: Sequence[int]) -> None:
        """Take these curves out of the map (a wall the laser sees through: `seen_through`)."""
        for cid in curve_ids:
            self._remove(cid)

    def integrate(
        self, observed: Sequence[Curve], viewpoint: tuple[float, float] | None = None
    ) -> list[int]:
        """Fold curves observed in the map frame into the map; the map curve id each went into.

        `viewpoint`: where the robot saw them from, (x, y) in the map frame [m] (its laser, to a
        small fraction of `FAR_VIEW_M`); with it, samples seen from farther weigh less, and a
        wall seen from far and from near stays one curve (module doc)."""
        matches = self.associate(observed, self.params.integrate)
        by_obs: dict[int, list[Match]] = {}
        for m in matches:
            by_obs.setdefault(m.observed, []).append(m)
        alias: dict[int, int] = {}  # merged-away id → the id that absorbed it

        def live(cid: int) -> int:
            while cid in alias:
                cid = alias[cid]
            return cid

        out, changed = [], set()
        for i, curve in enumerate(observed):
            found = sorted(by_obs.get(i, []), key=lambda m: m.mean_distance)
            targets = list(dict.fromkeys(live(m.map_id) for m in found))
            view = CurveSamples.of(curve)
            scale = (
                np.ones(len(view.s))
                if viewpoint is None
                else range_scale(np.linalg.norm(view.points - np.asarray(viewpoint), axis=1))
            )
            # an observation bridging map curves extends the best one into the others, which the
            # merge test then absorbs if they are the same wall
            cid = targets[0] if targets and self._fold(targets[0], view, scale) else None
            if cid is None:
                twin = self._wide_twin(curve, float(scale.max()))
                cid = twin if twin is not None and self._fold(twin, view, scale) else None
            if cid is None:
                cid = self._add(view, 1.0, float(np.median(scale)))
            changed.add(cid)
            out.append(cid)
        for cid in sorted(changed):
            for gone, into in self._merge_overlapping(live(cid)):
                alias[gone] = into
        return [live(c) for c in out]

    def _wide_twin(self, curve: Curve, view_scale: float) -> int | None:
        """The map curve an observation not folded at the integration gate matches at that gate
        widened by the larger range scale of the two (the observation's farthest sample, the map
        curve's best view) × `UNION_MAX_RMS_M` (= range × `VIEW_HEADING_TOL`); None if none, or
        both near."""
        p, index = self.params.integrate, self._get_index()
        if index is None:
            return None
        most = max(view_scale, index.max_scale)
        if most <= 1.0:
            return None
        probe = curve.sample(p.spacing_m)
        near = index.curves_near(probe, p.gate_m + UNION_MAX_RMS_M * most)
        scale = max([view_scale] + [self._entries[c].scale for c in near])
        if scale <= 1.0:
            return None
        shift = UNION_MAX_RMS_M * scale
        wide = replace(
            p, gate_m=p.gate_m + shift, max_mean_distance_m=p.max_mean_distance_m + shift
        )
        matches = self.associate([curve], wide)
        return min(matches, key=lambda m: m.mean_distance).map_id if matches else None

    def _add(self, samples: CurveSamples, weight: float, scale: float = 1.0) -> int:
        cid = self._next_id
        self._next_id += 1
        self._set(cid, samples, weight, scale)
        return cid

    def _set(self, cid: int, samples: CurveSamples, weight: float, scale: float) -> None:
        self._entries[cid] = _Entry(samples.curve, samples, weight, scale)
        self._index = None
        self._curves = None

    def _remove(self, cid: int) -> None:
        del self._entries[cid]
        self._index = None
        self._curves = None

    def _fold(self, cid: int, view: CurveSamples, scale: np.ndarray) -> bool:
        """Extend map curve `cid` with an observation sampled as `view` (its samples' range scales
        `scale`); False when their union is refused."""
        e = self._entries[cid]
        new = union_fit(e.samples, e.weight, view, 1.0, self.params, e.scale, scale)
        if new is None:
            return False
        view_scale = float(np.median(scale))  # a far view counts 1 / scale² of an observation
        weight = min(e.weight + view_scale**-2, self.params.max_weight)
        self._set(cid, CurveSamples.of(new), weight, min(e.scale, view_scale))
        return True

    def _absorb(self, cid: int, other: int) -> bool:
        """Merge map curve `other` into `cid`; False (both kept) when their union is refused."""
        e, o = self._entries[cid], self._entries[other]
        new = union_fit(e.samples, e.weight, o.samples, o.weight, self.params, e.scale, o.scale)
        if new is None:
            return False
        self._remove(other)
        weight = min(e.weight + o.weight, self.params.max_weight)
        self._set(cid, CurveSamples.of(new), weight, min(e.scale, o.scale))
        return True

    def _merge_overlapping(self, cid: int) -> list[tuple[int, int]]:
        """Absorb every map curve that overlaps curve `cid` (the merge thresholds, either way)."""
        p = self.params.merge
        merged = []
        refused: set[int] = set()
        again = True
        while again and cid in self._entries:
            again = False
            mine = self._entries[cid]
            probe = ObservedSamples.of(mine.curve, p.spacing_m)
            near = self._get_index().curves_near(probe.points, p.gate_m) - {cid} - refused
            for other in sorted(near):
                theirs = self._entries[other]
                if (
                    match_pair(probe, theirs.samples, p) is None
                    and match_pair(ObservedSamples.of(theirs.curve, p.spacing_m), mine.samples, p)
                    is None
                ):
                    continue
                if not self._absorb(cid, other):
                    refused.add(other)
                    continue
                merged.append((other, cid))
                again = True
                break
        return merged


def union_fit(
    base: CurveSamples,
    base_weight: float,
    other: CurveSamples,
    other_weight: float,
    params: MapParams,
    base_scale: float = 1.0,
    other_scale: np.ndarray | float = 1.0,
) -> Curve | None:
    """One cubic through the samples of two overlapping curves, ordered along `base` (module doc).

    Past base's ends, other's samples extend it only while they keep base's end direction within
    `EXTEND_MAX_TURN`: an observation that rounds a corner does not drag the wall round it. A real
    end of either curve ends the union there: the other curve's samples beyond it are dropped (a
    first, distant view that rounded a corner is cut back where a later view saw the corner).
    None when the cubic misses the union's samples by more than `UNION_MAX_RMS_M` (RMS, each miss
    over its sample's range scale): the two are not one smooth curve after all (two sides of a
    pillar, a wall and its reflection...). `base_scale`, `other_scale` (a number or one per sample
    of `other`): the samples' range scales (`range_scale`), which multiply their σ."""
    o_scale = np.broadcast_to(np.asarray(other_scale, float), other.s.shape)
    proj = base.project(other.points)
    inside = ~proj.clamped
    if np.sum(np.einsum("ij,ij->i", other.tangents, proj.tangent)[inside]) < 0.0:
        s_before = other.s
        other = CurveSamples.of(other.curve.reversed())
        o_scale = np.interp(other.s[-1] - other.s, s_before, o_scale)
        proj = base.project(other.points)
        inside = ~proj.clamped
    tol = params.end_merge_tol_m
    pos = _order_along(proj.s, inside, other.s, base.s[-1])  # other's samples along base [m]
    keep_o = _extension(other, inside, base)
    keep_b = np.ones(len(base.s), dtype=bool)
    a, b = base.curve, other.curve
    if b.start_is_end and not _runs_on(base, base.s < pos[0] - tol, -other.tangents[0]):
        keep_b &= base.s >= pos[0] - tol
    if b.end_is_end and not _runs_on(base, base.s > pos[-1] + tol, other.tangents[-1]):
        keep_b &= base.s <= pos[-1] + tol
    if a.start_is_end and not _runs_on(other, keep_o & (pos < -tol), -base.tangents[0], pos):
        keep_o &= pos >= -tol
    if a.end_is_end and not _runs_on(
        other, keep_o & (pos > base.s[-1] + tol), base.tangents[-1], pos
    ):
        keep_o &= pos <= base.s[-1] + tol
    redrawn = np.zeros_like(keep_b)
    if float(np.median(o_scale)) <= base_scale:
        redrawn = keep_b & _redrawn_ends(base, pos, keep_o, tol)
    else:  # a farther view neither redraws nor extends a closer one's curve: its end would hook
        keep_o &= (pos >= -tol) & (pos <= base.s[-1] + tol)
    keep_b &= ~redrawn
    u = np.concatenate([base.s[keep_b], pos[keep_o]])
    pts = np.concatenate([base.points[keep_b], other.points[keep_o]])
    sig = np.concatenate(
        [
            (base_scale * _sample_sigma(base, base_weight))[keep_b],
            (o_scale * _sample_sigma(other, other_weight))[keep_o],
        ]
    )
    scale = np.concatenate([np.full(np.count_nonzero(keep_b), base_scale), o_scale[keep_o]])
    order = np.argsort(u, kind="stable")
    u, pts, sig, scale = u[order], pts[order], sig[order], scale[order]
    pts = np.ascontiguousarray(pts)
    try:
        t, P = fit_spline(u - u[0], pts, sig, params.knot_spacing_m)
    except np.linalg.LinAlgError:  # samples piled on a few parameters (a view end-on): no union
        return None
    # the redrawn end still vetoes a union that misses it (another wall taken for the extension)
    u_all = np.concatenate([u, np.clip(base.s[redrawn], u[0], u[-1])])
    miss = spline_points(t, P, u_all - u[0]) - np.concatenate([pts, base.points[redrawn]])
    miss /= np.concatenate([scale, np.full(np.count_nonzero(redrawn), base_scale)])[:, None]
    if math.sqrt(float(np.mean(np.sum(miss * miss, axis=1)))) > UNION_MAX_RMS_M:
        return None
    ub, uo = base.s[keep_b], pos[keep_o]
    flags_b = (a.start_is_end and bool(keep_b[0]), a.end_is_end and bool(keep_b[-1]))
    flags_o = (b.start_is_end and bool(keep_o[0]), b.end_is_end and bool(keep_o[-1]))
    start = _end_flag(_reach(ub, 0), _reach(uo, 0), flags_b[0], flags_o[0], tol)
    end = _end_flag(_reach(ub, 1), _reach(uo, 1), flags_b[1], flags_o[1], tol)
    return Curve(DEGREE, t, P, start, end)


def range_scale(ranges: np.ndarray) -> np.ndarray:
    """How much less a sample seen from `ranges` [m] is worth: its σ's factor, 1 up to
    `FAR_VIEW_M`, range / FAR_VIEW_M beyond (the shift of a `VIEW_HEADING_TOL` heading error)."""
    return np.maximum(1.0, np.asarray(ranges, float) / FAR_VIEW_M)


def _redrawn_ends(
    base: CurveSamples, pos: np.ndarray, keep_o: np.ndarray, tol: float
) -> np.ndarray:
    """Mask of base's samples to redraw: the last `END_REDRAW_M` at each cut end of base that the
    other curve runs past (by more than `tol` [m]) and covers. A cubic's cut end is its
    least determined stretch (one view's far, noisy end, fitted from one side), and a curve's
    weight is that of its best-seen part: kept, it would set at that weight and each extension
    would add its end's error to the wall (on a curved wall: a hook the pose then follows)."""
    redraw = np.zeros(len(base.s), dtype=bool)
    length = float(base.s[-1])
    if length <= 2.0 * END_REDRAW_M or not np.any(keep_o):
        return redraw
    u = pos[keep_o]
    if not base.curve.start_is_end and u.min() < -tol and u.max() > END_REDRAW_M:
        redraw |= base.s < END_REDRAW_M
    if not base.curve.end_is_end and u.max() > length + tol and u.min() < length - END_REDRAW_M:
        redraw |= base.s > length - END_REDRAW_M
    return redraw


def _reach(u: np.ndarray, end: int) -> float:
    """How far [m] a set of sample positions along the base reaches outwards at its start (end 0:
    -min) or end (1: max); -inf for none."""
    if not len(u):
        return -math.inf
    return float(-u.min()) if end == 0 else float(u.max())


def _extension(other: CurveSamples, inside: np.ndarray, base: CurveSamples) -> np.ndarray:
    """Mask of other's samples to use: inside base, and past each end of base the stretch that
    keeps base's end tangent within `EXTEND_MAX_TURN`."""
    idx = np.flatnonzero(inside)
    keep = np.ones(len(other.s), dtype=bool)
    if len(idx) == 0:
        return keep
    cos_max = math.cos(EXTEND_MAX_TURN)
    before = other.tangents[: idx[0]] @ base.tangents[0] < cos_max
    if np.any(before):  # the last deviating sample before the overlap, and everything before it
        keep[: int(np.flatnonzero(before)[-1]) + 1] = False
    after = other.tangents[idx[-1] + 1 :] @ base.tangents[-1] < cos_max
    if np.any(after):
        keep[idx[-1] + 1 + int(np.flatnonzero(after)[0]) :] = False
    return keep


def _runs_on(
    c: CurveSamples, beyond: np.ndarray, outward: np.ndarray, pos: np.ndarray | None = None
) -> bool:
    """True when curve c's samples `beyond` the other curve's real end run on straight past it
    (every one within `EXTEND_MAX_TURN` of the end's direction `outward`, either orientation of c)
    for more than `END_OVERRULE_M` (`pos`: their positions along the base, default c's own s)."""
    if np.count_nonzero(beyond) < 2:
        return False
    u = (c.s if pos is None else pos)[beyond]
    if float(u.max() - u.min()) <= END_OVERRULE_M:
        return False
    return bool(np.all(np.abs(c.tangents[beyond] @ outward) >= math.cos(EXTEND_MAX_TURN)))


def _order_along(
    s_proj: np.ndarray, inside: np.ndarray, s_own: np.ndarray, length: float
) -> np.ndarray:
    """Positions [m] along the base curve of the other curve's samples: their projection inside it,
    their own arc length beyond its ends (or, with no overlap at all, after / before it)."""
    idx = np.flatnonzero(inside)
    if len(idx) == 0:
        return length + s_own if s_proj[0] >= 0.5 * length else s_own - s_own[-1]
    k0, k1 = idx[0], idx[-1]
    out = s_proj.copy()
    out[:k0] = s_proj[k0] - (s_own[k0] - s_own[:k0])
    out[k1 + 1 :] = s_proj[k1] + (s_own[k1 + 1 :] - s_own[k1])
    return out


def _sample_sigma(c: CurveSamples, weight: float) -> np.ndarray:
    sig = np.full(len(c.s), UNION_SIGMA_M / math.sqrt(weight))
    if c.curve.start_is_end:
        sig[0] *= END_SIGMA_FRACTION
    if c.curve.end_is_end:
        sig[-1] *= END_SIGMA_FRACTION
    return sig


def _end_flag(reach_b: float, reach_o: float, flag_b: bool, flag_o: bool, tol: float) -> bool:
    """The union's flag at one end: that of the curve reaching farther out there by more than
    `tol` [m] (reach = signed distance outwards along the base), else real if either is real."""
    if reach_o > reach_b + tol:
        return flag_o
    if reach_b > reach_o + tol:
        return flag_b
    return flag_b or flag_o
