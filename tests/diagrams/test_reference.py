"""diagrams/reference.py: the run's reference resolved once (``RunReference``), held
against the formulas it reads (the Lissajous curve's closed form, the path's time law)
and against finite differences of its own points."""

import math

import numpy as np
import pytest
from pydrake.math import RigidTransform

from redres.diagrams.config import Config, ConfigError, parse_config
from redres.diagrams.reference import resolve_reference
from redres.diagrams.scenario import resolve_scenario
from redres.systems.lissajous_reference import lissajous_point
from redres.systems.path_reference import resolve_path_file

STAR_SVG = resolve_path_file("star.svg")


def _path_config(**path) -> Config:
    fields = {"file": str(STAR_SVG), "element": "circle", "scale": 0.001, "closed": True}
    fields |= path
    text = ", ".join(f"{k}: {v}" for k, v in fields.items())
    return parse_config(f"path: {{{text}}}\nsimulation: {{duration: 1.0}}\n")


def test_the_lissajous_curve_from_its_closed_form():
    c = Config()
    ref = resolve_reference(c)
    li, X_WP = c.lissajous, c.X_WP
    assert ref.law is None and ref.duration() == li.period()
    for t in np.linspace(0.0, li.period(), 7):
        # the paper's Sec. VI-B: x_P = a cos(w_x t - d_x), y_P = b cos(w_y t - d_y)
        p_PC = [
            li.a * math.cos(li.omega_x * t - li.delta_x),
            li.b * math.cos(li.omega_y * t - li.delta_y),
            0.0,
        ]
        np.testing.assert_allclose(ref.point(t).p_WC, X_WP.multiply(p_PC), atol=1e-12)
    # points_P (the drawn curve, its length): the points the controller's reference
    # (lissajous_point, every tick) is at, at the same times
    points_P, times = ref.points_P(401), np.linspace(0.0, li.period(), 401)
    for k in (0, 57, 200, 333, 400):
        expected = lissajous_point(times[k], li, RigidTransform()).p_WC
        np.testing.assert_allclose(points_P[k], expected, rtol=0, atol=1e-15)
    # points_W: one closed period (first point = last), on the plate in W
    points = ref.points_W(401)
    np.testing.assert_allclose(points[:, 0], points[:, -1], atol=1e-12)
    np.testing.assert_allclose(points, X_WP.multiply(ref.points_P(401).T), atol=1e-15)


def test_the_lissajous_speed_reach_and_length_against_sampled_differences():
    ref = resolve_reference(Config())
    p = ref.points_P(200001)
    dt = ref.duration() / (len(p) - 1)
    speeds = np.linalg.norm(np.diff(p, axis=0), axis=1) / dt
    speed, reach = ref.speed_and_reach()
    # the fastest (|a w_x|, |b w_y| combined: reached on the paper's curve, where both
    # sines peak together) is the fastest sampled speed; the farthest point no farther
    # than the reach
    assert speeds.max() == pytest.approx(speed, rel=1e-6)
    assert np.linalg.norm(p, axis=1).max() <= reach * (1 + 1e-12)
    info = ref.info()
    assert info["kind"] == "lissajous" and info["corners"] == 0
    assert info["length_m"] == pytest.approx(np.sum(speeds) * dt, rel=1e-6)


def test_a_path_is_read_once_and_drawn_from_its_samples():
    c = _path_config()
    ref = resolve_reference(c)
    law = ref.law
    assert law is not None and ref.duration() == law.duration
    # a circle of radius 0.04 m (the SVG's circle at scale 0.001) about the plate's origin
    radii = np.linalg.norm(ref.points_P()[:, :2], axis=1)
    np.testing.assert_allclose(radii, 0.04, atol=1e-9)
    # the start of the path is where the reference starts
    np.testing.assert_allclose(ref.point(0.0).p_WC, ref.points_W(2)[:, 0], atol=1e-12)
    speed, reach = ref.speed_and_reach()
    assert speed == pytest.approx(c.path.speed, rel=1e-9)
    assert reach == pytest.approx(0.04, abs=1e-9)
    assert ref.info()["length_m"] == pytest.approx(2 * math.pi * 0.04, rel=1e-6)


def test_a_path_off_the_plate_names_the_path_and_the_plate():
    with pytest.raises(ConfigError, match=r"path.*outside the plate.*plate\.size"):
        _path_config(scale=0.01)  # a circle of 0.4 m radius on the default plate: at load
    c = _path_config()
    c.path.scale = 0.01  # edited in Python after the load: caught where it is resolved
    with pytest.raises(ValueError, match=r"path.*plate\.size"):
        resolve_reference(c)
    with pytest.raises(ConfigError, match=r"^my file: path"):
        resolve_scenario(c, "my file")
