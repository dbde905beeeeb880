"""Online calibration of the odometry's distance scale from the corrected motion.

Wheel odometry reads distances a systematic few tenths of a percent to a few percent off (tyre
pressure, worn or mis-specified wheel diameters: UMBmark's scale error). Where the map observes
the pose along the direction of motion the corrections remove that error; where it does not (a
featureless corridor) the pose follows the odometry, and a 1 % scale error drifts 1 cm per metre.
The scale is estimated from the localized motion itself:

    scale = (Σ v_k·û_k + PRIOR_M) / (Σ |u_k| + PRIOR_M)

over consecutive tracked updates k, u_k the raw odometric increment, û_k its direction and v_k
the corrected pose's increment. Within a run of consecutive updates the correction noise
telescopes (Σ v_k = true motion + ε_end − ε_start), so the estimate converges at the rate of the
odometry's own random error; updates whose along-track position the map does not observe move by
the calibrated prediction and so leave the estimate where it is, and a later correction against
a map seen before (the drift those updates accumulated) counts over their distance too. A
correction larger than MAX_STEP_CORRECTION (a re-association, a recovery) is no calibration
evidence and breaks the run, as does a pose set from outside (a kidnap, a frame change).
"""

from __future__ import annotations

import math

from bsplam.geometry.se2 import Pose

PRIOR_M = 2.0  # [m] pseudo-distance at scale 1: the first metres of evidence move it gently
MAX_SCALE_ERROR = 0.05  # the estimate stays within ±5 % of the odometry's nominal scale
MAX_STEP_CORRECTION = 0.05  # [m] a larger one-step correction is not calibration evidence
MIN_TURN_RADIUS = 0.25  # [m] an increment with less translation per radian of rotation is a turn:
# its translation is mostly the odometry's noise (a turn in place reads millimetres of motion), and
# |u| of pure noise would count as distance the corrected pose never moved


class OdometryScale:
    """Running estimate of the factor that turns odometric distances into true ones."""

    def __init__(self) -> None:
        self.moved = 0.0  # [m] Σ v_k·û_k: corrected motion along the odometric increments
        self.read = 0.0  # [m] Σ |u_k|: the odometry's distances over the same updates

    @property
    def scale(self) -> float:
        """True distance per odometric metre."""
        s = (self.moved + PRIOR_M) / (self.read + PRIOR_M)
        return min(max(s, 1.0 - MAX_SCALE_ERROR), 1.0 + MAX_SCALE_ERROR)

    def apply(self, odom_delta: Pose) -> Pose:
        """The odometric increment (robot frame) with its translation rescaled."""
        s = self.scale
        return Pose(odom_delta.x * s, odom_delta.y * s, odom_delta.theta)

    def observe(self, odom_delta: Pose, before: Pose, after: Pose, predicted: Pose) -> None:
        """Account one tracked update: raw increment `odom_delta`, the pose `before` it, the pose
        `after` it (corrected or the prediction) and the calibrated `predicted` pose."""
        d = math.hypot(odom_delta.x, odom_delta.y)
        if d == 0.0 or d < MIN_TURN_RADIUS * abs(odom_delta.theta):
            return
        c = predicted.between(after)
        if math.hypot(c.x, c.y) > MAX_STEP_CORRECTION:
            return
        v = before.between(after)
        self.moved += (v.x * odom_delta.x + v.y * odom_delta.y) / d
        self.read += d
