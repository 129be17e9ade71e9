"""The run's reference, whichever it is: the paper's Lissajous curve (``lissajous:``) or
the user's path (``path:``, ``systems.path_reference``), resolved once into a
:class:`RunReference` (``resolve_reference``: a path's file read, its time law computed
and every point checked on the plate). The run's ``Scenario`` holds it; the start
posture, the builders, the drawings and the summary read it there.

``resolve_reference`` takes a ``Config`` (not imported here: ``diagrams.config``
imports this module, for a path's default duration, one traversal).
"""

from __future__ import annotations

import copy
import dataclasses
import math

import numpy as np
from pydrake.math import RigidTransform

from redres.systems.lissajous_reference import (
    LissajousParameters,
    lissajous_point,
    lissajous_points_P,
)
from redres.systems.path_reference import PathTimeLaw, path_point
from redres.systems.task_state import ContactReference

__all__ = ["RunReference", "resolve_reference"]

#: A path is drawn (recording, tool_path.png) with at most this many of its samples.
MAX_DRAWN_POINTS = 20000


@dataclasses.dataclass(frozen=True)
class RunReference:
    """The run's reference on the plate at rest, resolved once.

    Attributes:
      lissajous: the ``lissajous`` section (a copy; used when ``law`` is None).
      law: the path's time law (``path:``), or None for the Lissajous curve.
      X_WP: the plate at rest's pose in W.
      laps: the path's laps (1 for the curve).
      run_duration: [s] the run's ``simulation.duration``: the span drawn of a Lissajous
        curve that does not close.
    """

    lissajous: LissajousParameters
    law: PathTimeLaw | None
    X_WP: RigidTransform
    laps: int
    run_duration: float

    def point(self, t: float) -> ContactReference:
        """The reference at time ``t`` [s] on the plate at rest."""
        if self.law is None:
            return lissajous_point(t, self.lissajous, self.X_WP)
        return path_point(t, self.law, self.X_WP)

    def duration(self) -> float:
        """[s] one traversal of the path (all its laps), or one period of the Lissajous
        curve (inf when its frequencies are incommensurate)."""
        return self.law.duration if self.law is not None else self.lissajous.period()

    def points_P(self, num_points: int = 2000) -> np.ndarray:
        """Points (N, 3) [m] in P of the whole reference: the path's samples (every k-th
        of a long one), or ``num_points`` over one closed period of the Lissajous curve
        (the run's duration when it does not close)."""
        if self.law is not None:  # the samples, at most MAX_DRAWN_POINTS of them (and the last)
            step = max(1, math.ceil(len(self.law.points_P) / MAX_DRAWN_POINTS))
            points = np.vstack([self.law.points_P[::step], self.law.points_P[-1:]])
            return np.column_stack([points, np.zeros(len(points))])
        period = self.lissajous.period()
        span = period if math.isfinite(period) else self.run_duration
        return lissajous_points_P(np.linspace(0.0, span, num_points), self.lissajous)

    def points_W(self, num_points: int = 2000) -> np.ndarray:
        """:meth:`points_P` in W on the plate at rest, (3, N) [m]."""
        return self.X_WP.multiply(self.points_P(num_points).T)

    def speed_and_reach(self) -> tuple[float, float]:
        """The fastest the reference moves along the plate [m/s] and its farthest point
        from the plate's origin [m]."""
        if self.law is None:
            li = self.lissajous
            return math.hypot(li.a * li.omega_x, li.b * li.omega_y), math.hypot(li.a, li.b)
        return float(self.law.v.max()), float(np.linalg.norm(self.law.points_P, axis=1).max())

    def info(self) -> dict:
        """``summary.json``'s ``reference``: kind, length [m], duration of one traversal
        [s] (None for a Lissajous curve that does not close) and corners (stops)."""
        if self.law is not None:
            return {
                "kind": "path",
                "length_m": self.law.length * self.laps,
                "duration_s": self.law.duration,
                "corners": self.law.corners,
            }
        p = self.points_P(20001)
        period = self.lissajous.period()
        return {
            "kind": "lissajous",
            "length_m": float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()),
            "duration_s": period if math.isfinite(period) else None,
            "corners": 0,
        }


def resolve_reference(config) -> RunReference:
    """The reference of ``config``: for a ``path:``, its file read, its time law computed
    and every point checked on the plate (``|x_P|``, ``|y_P|`` within half of
    ``plate.size``). Raises ValueError naming the ``path.*`` field."""
    law = None
    if config.path is not None:
        law = PathTimeLaw(config.path, "path")  # copies the parameters
        half_x, half_y = 0.5 * config.plate.size[0], 0.5 * config.plate.size[1]
        law.check_within(half_x, half_y, "path", "half of plate.size")
    return RunReference(
        copy.deepcopy(config.lissajous),
        law,
        config.X_WP,
        config.path.laps if config.path is not None else 1,
        float(config.simulation.duration),
    )
