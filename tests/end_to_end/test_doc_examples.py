"""The Python examples of the README and the documentation pages run as written.

Every ```python block of README.md and docs/**/*.md is either run here, top to bottom,
in a folder of its own (with the files it reads made first), or listed in FRAGMENTS
with the reason it is not a whole program and the test that runs what it stands for."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from helpers import ROOT

#: Closed-loop runs: out of the fast loop.
pytestmark = pytest.mark.slow

_ADD = "from redres.diagrams import AddActiveDofScatter, AddLissajousReference, AddTaskController"
_SCRIPT = "docs/examples/own_plant.py (tests/diagrams/test_task_controller.py runs it)"
#: (page, first line) of the blocks that are not whole programs, and what runs them.
FRAGMENTS = {
    ("README.md", _ADD): f"the user's own builder and plant: {_SCRIPT}",
    ("docs/howto/own_plant.md", _ADD): f"the user's own builder and plant: {_SCRIPT}",
    ("docs/howto/own_plant.md", "from redres.models.descriptions import add_arm_model"): (
        f"into the user's plant: {_SCRIPT}"
    ),
}


def _blocks() -> list[tuple[str, int, str]]:
    pages = [ROOT / "README.md"] + sorted(
        p for p in (ROOT / "docs").rglob("*.md") if "_build" not in p.parts
    )
    out = []
    for page in pages:
        text = page.read_text()
        for i, m in enumerate(re.finditer(r"^```python\n(.*?)^```", text, re.M | re.S)):
            out.append((str(page.relative_to(ROOT)), i, m.group(1)))
    return out


BLOCKS = _blocks()


def _setup(page: str, folder: Path) -> None:
    """The files a block reads, made where it runs."""
    if page == "docs/howto/own_path.md":  # a closed seam: a 4 cm square, x y [m]
        (folder / "seam.csv").write_text("0,0\n0.04,0\n0.04,0.04\n0,0.04\n")
    if page == "docs/reference/outputs.md":  # a short run's logs
        from redres.experiments.cli import main

        assert main(["trace", "--duration", "0.2", "--no-record", "--out", "results/trace"]) == 0


def test_every_block_is_run_or_named_a_fragment():
    firsts = {(page, code.splitlines()[0]) for page, _, code in BLOCKS}
    assert set(FRAGMENTS) <= firsts, "a fragment listed here is no longer on its page"
    assert len(BLOCKS) >= 6


@pytest.mark.parametrize(
    "page, index, code",
    [b for b in BLOCKS if (b[0], b[2].splitlines()[0]) not in FRAGMENTS],
    ids=lambda x: str(x) if not isinstance(x, str) or "\n" not in x else "code",
)
def test_the_block_runs_as_written(page, index, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("MPLBACKEND", "Agg")
    _setup(page, tmp_path)
    exec(compile(code, f"{page}[{index}]", "exec"), {"__name__": "__doc_example__"})
