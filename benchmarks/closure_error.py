"""Where a run's loop-closure error comes from: one `bsplam run`, its keyframes scored against the truth.

Runs the very `SplamRun` of `bsplam run` (same seed, same metrics.json figures), keeps the keyframes
its final loop closure is given, and reports, against the true keyframe poses (start frame):

- the closed keyframes' RMSE, and how much of it is one rotation about the start (the best such
  rotation and the RMSE left after it): a map right in shape but turned, or bent;
- the same closure with the first K keyframes held at their true poses, for each K of `--hold`:
  the K at which the RMSE drops is where the turn enters (lirmm seed 0: 0.097 m with 0-12 held,
  0.035 m with 0-18, the drive out of the spin at the root);
- the graph re-registered from the true relative poses instead of the online ones: if that
  closure is no better, the registrations themselves carry the error (their scans' noise); if it
  is much better, they follow their guess (a direction they do not observe).

    PYTHONPATH=src .venv/bin/python benchmarks/closure_error.py lirmm --seed 0 [--hold 13 19 40]
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from bsplam.backend.loop_closure import Keyframe, close_loops, keyframe_graph
from bsplam.backend.pose_graph import component_anchors, optimize
from bsplam.geometry.se2 import Pose
from bsplam.io.worldfile import load_world
from bsplam.pipeline.run import RunOptions, SplamRun


class RecordingRun(SplamRun):
    """`SplamRun` that keeps the keyframes its final loop closure is given."""

    keyframes_closed: list[Keyframe]

    def _close_loops(self, est, odom, keyframes, curves, gt, scored, tree):  # noqa: ANN001,ANN202
        self.keyframes_closed = self._keyframes(keyframes, odom, self._epochs(len(est)))
        return super()._close_loops(est, odom, keyframes, curves, gt, scored, tree)


def rmse(X: np.ndarray, T: np.ndarray) -> float:
    """Position RMSE [m] of poses X against T (both (N, 3))."""
    return float(np.sqrt(np.mean(np.sum((X[:, :2] - T[:, :2]) ** 2, axis=1))))


def best_rotation(X: np.ndarray, T: np.ndarray) -> tuple[float, float]:
    """The rotation about the start [rad] that brings X's positions nearest T's (least squares,
    closed form: the angle of Σ x̄ t, x and t as complex numbers), and the RMSE [m] left after it."""
    x, t = X[:, :2], T[:, :2]
    a = math.atan2(float(np.sum(x[:, 0] * t[:, 1] - x[:, 1] * t[:, 0])), float(np.sum(x * t)))
    c, s = math.cos(a), math.sin(a)
    turned = x @ np.array([[c, s], [-s, c]])
    return a, float(np.sqrt(np.mean(np.sum((turned - t) ** 2, axis=1))))


def report(name: str, X: np.ndarray, T: np.ndarray) -> None:
    a, left = best_rotation(X, T)
    print(
        f"{name:<44} keyframe RMSE {rmse(X, T):.4f} m; best rotation about the start "
        f"{math.degrees(a):+.3f}° leaves {left:.4f} m"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("world")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hold", type=int, nargs="*", default=[13, 19, 40, 100])
    args = ap.parse_args()

    run = RecordingRun(load_world(args.world), RunOptions(seed=args.seed))
    result = run.run()
    kfs = run.keyframes_closed
    truth = np.array([result.gt[k.step] for k in kfs]).reshape(-1, 3)  # start frame
    online = np.array([k.pose.as_array() for k in kfs]).reshape(-1, 3)
    print(f"{args.world} seed {args.seed}: {len(kfs)} keyframes")
    report("online", online, truth)
    graph = keyframe_graph(kfs)
    fixed = component_anchors(len(kfs), graph.edges)
    closed = optimize(online, graph.edges, fixed=fixed).poses
    report("closed", closed, truth)
    for k in args.hold:
        if not 0 < k <= len(kfs):
            continue
        start = online.copy()
        start[:k] = truth[:k]
        held = optimize(start, graph.edges, fixed=sorted(set(fixed) | set(range(k)))).poses
        report(f"closed, keyframes 0-{k - 1} held at the truth", held, truth)
    at_truth = [dataclasses.replace(kf, pose=Pose(*p)) for kf, p in zip(kfs, truth, strict=True)]
    report("closed, registered from the true poses", close_loops(at_truth).poses, truth)


if __name__ == "__main__":
    main()
