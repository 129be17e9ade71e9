"""The precision benchmark (experiments/bench/precision.py): a closed loop from the paper's
start posture (the singular-region row at its bound for its first seconds, then off it),
every tick's QP solved exactly beside OSQP's command. Its shape; the exact solutions meet
their KKT conditions (and the check catches one that does not); without a row at its
bound OSQP's command is within the bound its own residuals imply; with one, the shipped
setting's command is measurably off and polish_active's exact; the committed page and
sentence are the generator's output of the committed JSON."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from redres.experiments.bench import precision as bp

DOCS = Path(__file__).resolve().parents[2] / "docs"
PARTS = ("active", "inactive")
QUANTITIES = ("relative", "absolute_rad_s", "tool_velocity_m_s")


@pytest.fixture(scope="module")
def measured():
    """4 s from the paper's start: 800 ticks, the first ~650 with the eta0 row at b0."""
    return bp.measure_scenario("paper_start", 4.0, 10, 1)


def test_the_scenarios_figures_have_their_shape(measured):
    figures, errors, active = measured
    assert figures["ticks"] == 800 == active.size
    assert 0 < figures["active_ticks"] == int(active.sum()) < figures["ticks"]
    assert set(figures["rows_active_ticks"]) == set(bp.ACTIVE_STATUS)
    assert figures["rows_active_ticks"]["singularity_row_active"] == figures["active_ticks"]
    assert set(figures["settings"]) == set(bp.SETTINGS) == set(errors)
    for name, s in figures["settings"].items():
        for part in PARTS:
            for quantity in QUANTITIES:
                stats = s[part][quantity]
                assert stats["median"] <= stats["p90"] <= stats["p99"] <= stats["max"]
            assert s["active"]["relative"]["ticks"] == figures["active_ticks"]
        assert s["inactive"]["relative"]["ticks"] == figures["ticks"] - figures["active_ticks"]
        assert s["tick_us"]["median"] > 0 and 1 <= s["mean_iterations"] <= s["max_iterations"]
        assert s["fallback_ticks"] == 0, name  # none in this scenario
        assert (
            s["ratio_vs_shipped"]
            == s["tick_us"]["median"] / figures["settings"]["shipped"]["tick_us"]["median"]
        ), name
    assert figures["settings"]["shipped"]["replay_matches_loop"]


def test_the_exact_solutions_meet_their_kkt_conditions(measured):
    assert measured[0]["exact_kkt_max"] < 1e-12


def test_the_kkt_check_catches_a_solution_that_is_not_one():
    """A 2-variable QP whose solution is known: min |x - (2, -3)|^2 / 2 on the box [-1, 1]^2
    is x* = (1, -1), multipliers (1, -2) (H x* + b + A^T mu = 0)."""
    qp = bp.TickQp(np.eye(2), np.array([-2.0, 3.0]), np.eye(2), -np.ones(2), np.ones(2), 2)
    exact = bp.exact_solution(qp)
    np.testing.assert_allclose(exact.x, [1.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(exact.multipliers, [1.0, -2.0], atol=1e-15)
    assert exact.active.all() and exact.kkt < 1e-15
    assert bp.kkt_residual(qp, np.array([1.0, -0.99]), exact.multipliers) > 1e-3  # not stationary
    assert bp.kkt_residual(qp, np.array([1.1, -1.0]), exact.multipliers) > 0.05  # infeasible
    # Stationary and feasible, but x_1 = 1 is at its upper bound with a negative multiplier
    # (a wrong sign), or at -0.5, off both bounds, with a nonzero one (complementarity).
    assert bp.kkt_residual(qp, np.array([1.0, 1.0]), np.array([1.0, -4.0])) > 0.1
    assert bp.kkt_residual(qp, np.array([1.0, -0.5]), np.array([1.0, -2.5])) > 0.1


def test_without_a_row_at_its_bound_the_command_is_within_osqps_residual_bound(measured):
    figures = measured[0]
    assert figures["inactive_ticks_checked"] > 100
    assert 0 < figures["inactive_error_over_tolerance_max"] <= 1.0


def test_with_a_row_at_its_bound_polish_active_gives_the_exact_command(measured):
    settings = measured[0]["settings"]
    assert settings["shipped"]["active"]["relative"]["max"] > 1e-4  # the shipped one is off
    assert settings["polish_active"]["active"]["relative"]["max"] < 1e-9


def test_the_committed_page_and_sentence_are_the_generators():
    data = json.loads((DOCS / bp.DATA).read_text())
    assert (DOCS / bp.PAGE).read_text() == bp.precision_page(data)
    assert (DOCS / bp.METHOD).read_text() == bp.method_page(DOCS)
    assert bp.SENTENCE_MARKERS[0] in (DOCS / bp.METHOD).read_text()


def test_a_skipped_section_says_why():
    assert bp.precision_table({"skipped": "no daqp"}) == "Precision: skipped (no daqp)."
