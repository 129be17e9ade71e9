"""The README is the front door: at most 250 lines, the two commands CI reads,
and its two headlines as ``experiments.readme`` writes them from the committed JSON
(docs/reproduce/reproduce.json and docs/reproduce/default.json, docs/bench.json), not
typed."""

import json

import pytest
from helpers import ROOT

from redres.experiments.readme import (
    SECTIONS,
    read_section,
    reproduction_markdown,
    sections,
    speed_markdown,
    write_sections,
)

README = (ROOT / "README.md").read_text()


def test_the_readme_is_at_most_250_lines():
    assert len(README.splitlines()) <= 250


def test_the_readme_shows_the_two_commands():
    for marker in ("<!-- main-command -->", "<!-- test-command -->"):
        assert README.count(marker) == 1
    assert ".venv/bin/redres reproduce" in README.split("<!-- main-command -->")[1][:200]
    assert ".venv/bin/pytest" in README.split("<!-- test-command -->")[1][:200]


@pytest.mark.parametrize("name", list(SECTIONS))
def test_the_readme_headlines_are_the_generated_ones(name):
    expected = sections(ROOT)[name]
    assert read_section(README, name) == expected, (
        f"README's {name} headline differs from its JSON: run "
        "python -m redres.experiments.readme --write"
    )


def test_the_reproduction_headline_has_every_claim_and_its_verdict():
    data = json.loads((ROOT / "docs" / "reproduce" / "reproduce.json").read_text())
    table = reproduction_markdown(data)
    rows = [line for line in table.splitlines() if line.startswith("| Fig.")]
    assert len(rows) == len(data["claims"])
    for row, claim in zip(rows, data["claims"], strict=True):
        assert row.endswith(f"| **{claim['verdict']}** |")
        assert claim["paper"].replace("|", "\\|") in row


def test_the_reproduction_headline_puts_the_default_runs_verdicts_beside():
    full = json.loads((ROOT / "docs" / "reproduce" / "reproduce.json").read_text())
    default = json.loads((ROOT / "docs" / "reproduce" / "default.json").read_text())
    # the default run is the README's main command: no flags, fewer and shorter starts
    assert default["settings"]["starts"] < full["settings"]["starts"]
    assert not default["settings"]["conditions"] and default["complete"]
    table = reproduction_markdown(full, default)
    rows = [line for line in table.splitlines() if line.startswith("| Fig.")]
    verdicts = {c["key"]: c["verdict"] for c in default["claims"]}
    assert set(verdicts) == {c["key"] for c in full["claims"]}
    for row, claim in zip(rows, full["claims"], strict=True):
        assert row.endswith(f"| **{claim['verdict']}** | {verdicts[claim['key']]} |")
    wall = default["timings_s"]["total_s"]
    assert f"{wall:.0f} s wall" in table
    assert f"estimated at {default['settings']['estimated_wall_s']:.0f} s" in table


def test_the_speed_headline_is_three_ratios_of_bench_json():
    bench = json.loads((ROOT / "docs" / "bench.json").read_text())
    table = speed_markdown(bench)
    assert f"{bench['ratio_tick_vs_diffik']:.2f}x |" in table
    assert f"{bench['ratio_simulation_tick_vs_diffik']:.2f}x |" in table
    assert f"{bench['speedup_analytic_vs_autodiff']:.1f}x faster |" in table
    # the ratios are those of the medians next to them
    tick, diffik = bench["controller_tick_us"]["median"], bench["diffik_tick_us"]["median"]
    assert f"{tick / diffik:.2f}x" == f"{bench['ratio_tick_vs_diffik']:.2f}x"


def test_write_sections_replaces_only_between_the_markers():
    text = "a\n<!-- speed-headline -->\nold\n<!-- /speed-headline -->\nb\n"
    assert write_sections(text, {"speed": "new"}) == (
        "a\n<!-- speed-headline -->\nnew\n<!-- /speed-headline -->\nb\n"
    )
    with pytest.raises(ValueError, match="needs one line"):
        write_sections("no markers", {"speed": "new"})
