"""The run's reference, whichever it is: the paper's Lissajous curve (``lissajous:``) or
the user's path (``path:``, ``systems.path_reference``). One place that knows both, for
the start posture, the drawings, the summary and the config checks (the builders pick
the system: ``diagrams.builders``).

Every function takes a ``Config`` (not imported here: ``diagrams.config`` imports this
module). A path's time law is computed once per distinct ``path:`` section and file
(cached by the section's values and the file's modification time).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from redres.systems.lissajous_reference import lissajous_point
from redres.systems.path_reference import PathTimeLaw, path_point, resolve_path_file
from redres.systems.task_state import ContactReference

__all__ = [
    "path_law",
    "reference_duration",
    "reference_info",
    "reference_point",
    "reference_points_P",
    "reference_speed_and_reach",
    "validate_reference",
]

#: A path is drawn (recording, tool_path.png) with at most this many of its samples.
MAX_DRAWN_POINTS = 20000

_LAWS: dict[tuple, PathTimeLaw] = {}
_MAX_LAWS = 8


def path_law(config) -> PathTimeLaw | None:
    """The time law of ``config.path`` (None for the Lissajous curve). Raises
    ValueError naming the ``path.*`` field."""
    params = config.path
    if params is None:
        return None
    file = resolve_path_file(params.file) if isinstance(params.file, str) else None
    try:
        mtime = file.stat().st_mtime_ns if file is not None else None
    except OSError:
        mtime = None
    key = (repr(dataclasses.astuple(params)), str(file), mtime)
    law = _LAWS.get(key)
    if law is None:
        law = PathTimeLaw(params, "path")  # copies the parameters
        if len(_LAWS) >= _MAX_LAWS:
            _LAWS.pop(next(iter(_LAWS)))
        _LAWS[key] = law
    return law


def reference_point(config, t: float) -> ContactReference:
    """The reference at time ``t`` [s] on the plate at rest."""
    law = path_law(config)
    if law is None:
        return lissajous_point(t, config.lissajous, config.X_WP)
    return path_point(t, law, config.X_WP)


def reference_duration(config) -> float:
    """[s] one traversal of the path (all its laps), or one period of the Lissajous
    curve (inf when its frequencies are incommensurate)."""
    law = path_law(config)
    return law.duration if law is not None else config.lissajous.period()


def reference_points_P(config, num_points: int = 2000) -> np.ndarray:
    """Points (N, 3) [m] in P of the whole reference: the path's samples (every k-th of a
    long one), or ``num_points`` over one closed period of the Lissajous curve (the run's
    duration when it does not close)."""
    law = path_law(config)
    if law is not None:  # the samples, at most MAX_DRAWN_POINTS of them (and the last)
        step = max(1, math.ceil(len(law.points_P) / MAX_DRAWN_POINTS))
        points = np.vstack([law.points_P[::step], law.points_P[-1:]])
        return np.column_stack([points, np.zeros(len(points))])
    params = config.lissajous
    period = params.period()
    span = period if math.isfinite(period) else config.simulation.duration
    ts = np.linspace(0.0, span, num_points)
    from pydrake.math import RigidTransform

    return np.array([lissajous_point(t, params, RigidTransform()).p_WC for t in ts])


def reference_speed_and_reach(config) -> tuple[float, float]:
    """The fastest the reference moves along the plate [m/s] and its farthest point
    from the plate's origin [m]."""
    law = path_law(config)
    if law is None:
        li = config.lissajous
        return math.hypot(li.a * li.omega_x, li.b * li.omega_y), math.hypot(li.a, li.b)
    return float(law.v.max()), float(np.linalg.norm(law.points_P, axis=1).max())


def reference_info(config) -> dict:
    """``summary.json``'s ``reference``: kind, length [m], duration of one traversal [s]
    (None for a Lissajous curve that does not close) and corners (stops)."""
    law = path_law(config)
    if law is not None:
        return {
            "kind": "path",
            "length_m": law.length * config.path.laps,
            "duration_s": law.duration,
            "corners": law.corners,
        }
    p = reference_points_P(config, 20001)
    period = config.lissajous.period()
    return {
        "kind": "lissajous",
        "length_m": float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum()),
        "duration_s": period if math.isfinite(period) else None,
        "corners": 0,
    }


def validate_reference(config) -> None:
    """The path's fields, its file and every point on the plate (``|x_P|``, ``|y_P|``
    within half of ``plate.size``). Raises ValueError naming the field."""
    law = path_law(config)
    if law is None:
        return
    half_x, half_y = 0.5 * config.plate.size[0], 0.5 * config.plate.size[1]
    law.check_within(half_x, half_y, "path", "half of plate.size")
