"""The reference curve as the pictures and summary.json's ``reference`` take it whole
(``Reference.points_P``, in arrays): the controller's own reference
(``lissajous_point``), point for point."""

import numpy as np
from pydrake.math import RigidTransform

from redres.diagrams.config import Config
from redres.diagrams.reference import resolve_reference
from redres.systems.lissajous_reference import (
    LissajousParameters,
    lissajous_point,
    lissajous_points_P,
)


def test_the_points_are_the_references_positions():
    rng = np.random.default_rng(5)
    for _ in range(20):
        params = LissajousParameters(
            *rng.uniform(0.01, 0.2, 2), *rng.uniform(-0.1, 0.1, 2), *rng.uniform(-np.pi, np.pi, 2)
        )
        ts = rng.uniform(-1e3, 1e3, 50)
        at_rest = RigidTransform()
        expected = np.array([lissajous_point(t, params, at_rest).p_WC for t in ts])
        np.testing.assert_array_equal(lissajous_points_P(ts, params), expected)


def test_the_whole_curve_is_one_period_of_it():
    reference = resolve_reference(Config())
    points = reference.points_P(2001)
    ts = np.linspace(0.0, reference.lissajous.period(), 2001)
    expected = [lissajous_point(t, reference.lissajous, RigidTransform()).p_WC for t in ts]
    np.testing.assert_array_equal(points, expected)
    np.testing.assert_allclose(points[0], points[-1], atol=1e-12)  # the curve closes
