"""Where a replayed map's curves in a box came from: each scan whose integrated curves reach the
box, the robot's pose then, and how far from the laser those curves were seen. A wall mapped as a
fan of copies laid down from far away (a long-range laser's 0.01 rad of heading error moves a wall
at 50 m by 0.5 m) shows here as origins at long range.

    python benchmarks/curve_origins.py ../shared/data/fr-clinic.clf.bz2 --box 330 370 -12 -3 \
        --max-scans 5000
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from itertools import islice
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bsplam.geometry.curve import Curve
from bsplam.geometry.se2 import Pose
from bsplam.io.carmen import LogRecord
from bsplam.localization.localizer import FitQuality
from bsplam.pipeline.replay import Replayer, ReplayOptions, check_inputs

SPACING = 0.1  # [m] curve samples tested against the box


class Origin(NamedTuple):
    """One observed curve integrated into the map with part of it inside the box."""

    scan: int  # index of the scan in the log
    pose: Pose  # the robot's estimated pose then (start frame)
    length_m: float  # length of the curve inside the box [m]
    range_min_m: float  # nearest and median distance from the robot of that part [m]
    range_median_m: float


class _Recording(Replayer):
    """A Replayer that notes, at each map update, the integrated curves reaching `box`."""

    def __init__(self, options: ReplayOptions, box: tuple[float, float, float, float]) -> None:
        super().__init__(options)
        self.box = box
        self.scan_index = 0
        self.origins: list[Origin] = []

    def _update_curve_map(
        self, observed: list[Curve], quality: FitQuality | None, rec: LogRecord
    ) -> None:
        before = self.keyframe_count
        super()._update_curve_map(observed, quality, rec)
        if self.keyframe_count == before:
            return
        x0, x1, y0, y1 = self.box
        for c in observed:
            local = c.sample(SPACING)
            world = self.pose.transform_points(local)
            inside = (
                (world[:, 0] >= x0)
                & (world[:, 0] <= x1)
                & (world[:, 1] >= y0)
                & (world[:, 1] <= y1)
            )
            n = int(inside.sum())
            if n >= 2:
                r = np.hypot(local[inside, 0], local[inside, 1])
                self.origins.append(
                    Origin(
                        self.scan_index,
                        self.pose,
                        SPACING * (n - 1),
                        float(r.min()),
                        float(np.median(r)),
                    )
                )


def origins(
    records: Iterable[LogRecord],
    box: tuple[float, float, float, float],
    options: ReplayOptions | None = None,
) -> list[Origin]:
    """Replay `records` and return the origins of the curves integrated into `box`
    (x_min, x_max, y_min, y_max [m], start frame)."""
    system = _Recording(options or ReplayOptions(), box)
    for k, rec in enumerate(records):
        system.scan_index = k
        system.step(rec)
    return system.origins


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("log", type=Path, help="CARMEN log")
    ap.add_argument(
        "--box", type=float, nargs=4, required=True, metavar=("XMIN", "XMAX", "YMIN", "YMAX")
    )
    ap.add_argument("--max-scans", type=int, default=None)
    ap.add_argument("--bin", type=int, default=100, help="scans per row of the summary")
    a = ap.parse_args()
    log = check_inputs(a.log, ReplayOptions(max_scans=a.max_scans))
    found = origins(islice(log, a.max_scans), tuple(a.box))
    if not found:
        print("no integrated curve reaches the box")
        return
    print(f"{len(found)} integrated curves reach the box, {sum(o.length_m for o in found):.1f} m")
    print("scans            curves  length [m]  range median [m]  robot x, y [m] (first)")
    rows: dict[int, list[Origin]] = {}
    for o in found:
        rows.setdefault(o.scan // a.bin * a.bin, []).append(o)
    for start, group in sorted(rows.items()):
        p = group[0].pose
        print(
            f"{start:>6}-{start + a.bin - 1:<6}  {len(group):>6}  {sum(o.length_m for o in group):>10.1f}"
            f"  {np.median([o.range_median_m for o in group]):>16.1f}  {p.x:.1f}, {p.y:.1f}"
        )
    r = np.array([o.range_median_m for o in found])
    w = np.array([o.length_m for o in found])
    order = np.argsort(r)
    cum = np.cumsum(w[order]) / w.sum()
    q = [float(r[order][np.searchsorted(cum, f)]) for f in (0.1, 0.5, 0.9)]
    print(f"range of the box's length, 10/50/90 %: {q[0]:.1f} / {q[1]:.1f} / {q[2]:.1f} m")


if __name__ == "__main__":
    main()
