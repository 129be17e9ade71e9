"""``lissajous_points_P``: the curve's points many at a time (the drawings, the summary's
length) against ``lissajous_point``, one time at a time (held against the paper's
closed form in test_lissajous_reference.py)."""

import numpy as np
from pydrake.math import RigidTransform

from redres.systems.lissajous_reference import (
    LissajousParameters,
    lissajous_point,
    lissajous_points_P,
)


def test_the_points_at_many_times_are_the_points_one_at_a_time():
    rng = np.random.default_rng(7)
    at_rest = RigidTransform()
    for params in [
        LissajousParameters(),  # the paper's curve
        LissajousParameters(0.05, 0.08, -0.4, 1.3, 0.2, -2.1),  # every field its own
    ]:
        ts = np.concatenate([[0.0], rng.uniform(-50.0, 700.0, 300)])
        points = lissajous_points_P(ts, params)
        assert points.shape == (ts.size, 3)
        expected = np.array([lissajous_point(t, params, at_rest).p_WC for t in ts])
        np.testing.assert_allclose(points, expected, rtol=0, atol=1e-15)
