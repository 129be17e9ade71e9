"""The figures of "From Drake's DiffIK to redres" (experiments/from_diffik.py): the
committed pages' generated parts are the generator's output of the committed JSON; the
JSON holds every case the page names, measured on a clean tree, and the figures the
issue's claims rest on; a page without its markers is named."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from redres.experiments import from_diffik as fd
from redres.systems.tasks import PoseTask

DOCS = Path(__file__).resolve().parents[2] / "docs"


@pytest.fixture(scope="module")
def data():
    return json.loads((DOCS / fd.DATA).read_text())


def test_the_committed_pages_are_the_generators(data):
    assert (DOCS / fd.COMPARISON_PAGE).read_text() == fd.comparison_page(DOCS)
    assert (DOCS / fd.TASKS_PAGE).read_text() == fd.tasks_page(DOCS)
    page = (DOCS / fd.COMPARISON_PAGE).read_text()
    assert fd.comparison_table(data) in page and fd.defaults_table(data["defaults"]) in page
    assert fd.give_table(data) in (DOCS / fd.TASKS_PAGE).read_text()


def test_the_json_is_a_full_measurement_of_a_clean_tree(data):
    p = data["provenance"]
    assert not data["quick"] and p["dirty"] is False and len(p["commit"]) == 40
    assert {"date", "versions", "machine"} <= set(p)
    cases = data["defaults"]["cases"]
    runs = {(c["case"], c["weight"], c["polish_active"]) for c in cases}
    names = {c["case"] for c in cases}
    assert len(runs) == len(cases) == 4 * len(names)  # each weight, with and without polish
    lines = {(c["direction"], c["speed_m_s"]) for c in cases if c["kind"] == "line"}
    assert lines == {(d, v) for d in fd.LINE_DIRECTIONS for v in fd.LINE_SPEEDS}
    assert {"far", "step", "wrist"} <= {c["kind"] for c in cases}
    assert sum(c["fallbacks"] for c in cases) == 0
    for c in cases:  # the controller's measures and the logged q: one eta0
        assert c["eta0_min_minus_b0"] == pytest.approx(c["eta0_min_minus_b0_at_q"], abs=1e-12)


def test_the_figures_the_claims_rest_on(data):
    """The line past the reach: ours never below b0 (within the solver's tolerance),
    Drake's below it; the pose task's weight within that tolerance on every case, the
    paper's not within 1e-3 on some."""
    d = data["defaults"]
    r = data["comparison"]["past-reach"]
    assert r["redres"]["eta0_min"] >= r["b0"] - d["solver_tolerance"]
    assert r["drake"]["eta0_min"] < r["b0"] and r["drake"]["first_below_b0_s"] is not None
    assert 0 < r["leaves_reach_s"] < r["duration_s"]
    ours = [c["eta0_min_minus_b0"] for c in d["cases"] if c["weight"] == "pose_task"]
    paper = [c["eta0_min_minus_b0"] for c in d["cases"] if c["weight"] == "paper"]
    assert min(ours) >= -d["solver_tolerance"] and min(paper) < -1e-3
    assert d["w0"]["pose_task"] == PoseTask.Config().singular_region_slack_weight


def test_write_writes_the_pages_and_a_page_without_markers_is_named(tmp_path, capsys):
    docs = tmp_path / "docs"
    for path in (fd.DATA, fd.COMPARISON_PAGE, fd.TASKS_PAGE):
        (docs / path).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(DOCS / path, docs / path)
    page = docs / fd.COMPARISON_PAGE
    page.write_text(page.read_text().replace("<!-- /from-diffik-comparison -->\n", "", 1))
    assert fd.main(["--write", "--docs", str(docs)]) == 2
    assert "from_diffik.md: needs one line <!-- from-diffik-comparison -->" in (
        capsys.readouterr().err
    )
    shutil.copy(DOCS / fd.COMPARISON_PAGE, page)
    (docs / fd.TASKS_PAGE).write_text(
        fd.tasks_page(DOCS).replace(fd.give_table(json.loads((DOCS / fd.DATA).read_text())), "")
    )
    assert fd.main(["--write", "--docs", str(docs)]) == 0
    assert (docs / fd.TASKS_PAGE).read_text() == (DOCS / fd.TASKS_PAGE).read_text()
    assert page.read_text() == (DOCS / fd.COMPARISON_PAGE).read_text()
