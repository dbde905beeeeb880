"""Figures of a `bsplam run`: figures/map.png, figures/kidnap.png and the --compare figure.

All in the start frame (the run's map frame): true walls faint grey, mapped B-spline curves blue,
the SRT (nodes, edges, Local Safe Regions faint orange), and the true (black), estimated (green)
and dead-reckoning (red) trajectories.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import TYPE_CHECKING

from matplotlib.figure import Figure
from matplotlib.patches import ConnectionPatch

from bsplam.io.figures import (
    add_scale_bar,
    draw_curves,
    draw_trajectories,
    draw_tree,
    draw_walls,
    world_in_frame,
)
from bsplam.io.outputs import atomic_write_bytes

if TYPE_CHECKING:
    from matplotlib.axes import Axes

    from bsplam.pipeline.run import RunResult

GT_COLOR, EST_COLOR, ODOM_COLOR = "black", "tab:green", "tab:red"


def _save(fig: Figure, path: Path) -> Path:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", bbox_inches="tight")
    return atomic_write_bytes(path, buf.getvalue())


def draw_run(ax: Axes, r: RunResult, title: str) -> None:
    """One run's map, tree and trajectories on `ax`."""
    walls = world_in_frame(r.world, r.world.start)
    draw_walls(ax, walls)
    if r.tree is not None:
        draw_tree(ax, r.tree)
    draw_curves(ax, r.curves)
    draw_trajectories(
        ax,
        [
            ("true", r.gt[:, :2], GT_COLOR),
            ("estimated", r.est[:, :2], EST_COLOR),
            ("odometry", r.odom[:, :2], ODOM_COLOR),
        ],
    )
    x0, y0, x1, y1 = walls.bounds()
    m = 0.03 * max(x1 - x0, y1 - y0)
    ax.set_xlim(x0 - m, x1 + m)
    ax.set_ylim(y0 - m, y1 + m)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (start frame)")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=9)
    add_scale_bar(ax)


def run_title(r: RunResult, metrics: dict) -> str:
    mode = "odometry only" if r.options.odometry_only else "B-spline localization"
    return (
        f"{r.world.name}, seed {r.options.seed}, {mode}: ATE {metrics['ate_rmse_m']:.3f} m, "
        f"map error {metrics['map_error_m']:.3f} m, collisions {metrics['collisions']}, "
        f"coverage {metrics['coverage']:.2f}"
    )


def write_map_figure(path: Path, r: RunResult, metrics: dict) -> Path:
    w = r.world.bounds()
    aspect = (w[3] - w[1] + 2) / (w[2] - w[0] + 2)
    fig = Figure(figsize=(11, max(4.0, 11 * aspect) + 0.8), dpi=130)
    ax = fig.add_subplot()
    draw_run(ax, r, run_title(r, metrics))
    ax.legend(loc="upper right", fontsize=7, framealpha=0.85)
    return _save(fig, path)


def write_compare_figure(
    path: Path, runs: list[tuple[RunResult, dict]], titles: list[str] | None = None
) -> Path:
    """The paper's Fig. 5: runs side by side (odometry only | localized), numbers in the titles."""
    w = runs[0][0].world.bounds()
    aspect = (w[3] - w[1] + 2) / (w[2] - w[0] + 2)
    fig = Figure(figsize=(8 * len(runs), max(3.5, 8 * aspect) + 0.8), dpi=120)
    axes = fig.subplots(1, len(runs))
    for i, (ax, (r, m)) in enumerate(zip(axes, runs)):
        draw_run(ax, r, titles[i] if titles else run_title(r, m))
    axes[0].legend(loc="upper right", fontsize=7, framealpha=0.85)
    fig.tight_layout()
    return _save(fig, path)


def write_kidnap_figure(path: Path, r: RunResult) -> Path:
    """The paper's Fig. 6-7: the map before the kidnap, the map built after it (its own frame),
    the matched landmarks joined by lines, and the merged result."""
    snaps = r.extra_figures.get("kidnap", [])
    n = max(1, len(snaps))
    fig = Figure(figsize=(15, 4.8 * n), dpi=110)
    axes = fig.subplots(n, 3, squeeze=False)
    walls = world_in_frame(r.world, r.world.start)
    for row, snap in zip(axes, snaps or [None]):
        old_ax, new_ax, merged_ax = row
        if snap is None:
            old_ax.set_title("no recovery", fontsize=9)
            continue
        draw_walls(old_ax, walls)
        draw_curves(old_ax, snap["old_curves"], label="map before the kidnap")
        old_ax.set_title(f"map kept aside (kidnap step {snap['kidnap_step']})", fontsize=9)
        draw_curves(new_ax, snap["new_curves"], color="tab:purple", label="map after the kidnap")
        new_ax.set_title("map built after the kidnap, from (0, 0, 0)", fontsize=9)
        lm_old, lm_new = snap.get("landmarks_old"), snap.get("landmarks_new")
        if lm_old is not None and len(lm_old):
            for ax, pts in ((old_ax, lm_old), (new_ax, lm_new)):
                ax.plot(pts[:, 0], pts[:, 1], "o", color="tab:red", ms=4, label="matched landmarks")
                for i, (x, y) in enumerate(pts):  # the same number marks a correspondence
                    ax.annotate(str(i), (x, y), xytext=(3, 3), textcoords="offset points",
                                fontsize=7, color="tab:red")  # fmt: skip
            for a, b in zip(lm_old, lm_new):  # each old landmark joined to its match in the new map
                fig.add_artist(ConnectionPatch(
                    a, b, "data", "data", axesA=old_ax, axesB=new_ax, color="tab:red", lw=0.6,
                    alpha=0.5,
                ))  # fmt: skip
        draw_walls(merged_ax, walls)
        draw_curves(merged_ax, snap["merged_curves"], label="merged map")
        moved = [c.transformed(snap["transform"]) for c in snap["new_curves"]]
        draw_curves(merged_ax, moved, color="tab:purple", lw=0.8, label="new map, eq. 3-5 + fit")
        if lm_old is not None and len(lm_old):  # matched pairs joined: old ↔ new after transform
            moved_lm = snap["transform"].transform_points(lm_new)
            for a, b in zip(lm_old, moved_lm):
                merged_ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:red", lw=1.0)
            merged_ax.plot(lm_old[:, 0], lm_old[:, 1], "o", color="tab:red", ms=3)
        T = snap["transform"]
        merged_ax.set_title(
            f"merged at step {snap['step']}: T = ({T.x:.2f} m, {T.y:.2f} m, {T.theta:.3f} rad)",
            fontsize=9,
        )
        for ax in row:
            ax.set_aspect("equal")
            ax.autoscale_view()
            ax.legend(loc="upper right", fontsize=7)
    fig.tight_layout()
    return _save(fig, path)
