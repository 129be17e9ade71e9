"""``redres bench``'s bus section (experiments/bench/bus.py): its
JSON's structure from a short run on memq (drive and robot-sim in this process), and
the tables and the sentence generated from such a JSON. No timing is asserted."""

import json
import math

import pytest
from helpers import ROOT

from redres.experiments.bench import bus as bus_bench
from redres.experiments.bench.tables import (
    benchmarks_markdown,
    benchmarks_page,
    bus_markdown,
    bus_sentence_page,
)
from redres.experiments.outputs import write_json
from redres.experiments.provenance import provenance

#: A closed-loop run (drive against robot-sim): out of the fast loop.
pytestmark = pytest.mark.slow

DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def section():
    """The section on memq only, both rates, 1 s each."""
    return bus_bench.bus_section(True, transports=("memq",), duration_s=1.0)


def _positive(x) -> bool:
    return isinstance(x, int | float) and math.isfinite(x) and x > 0


def test_the_section_on_memq_has_every_figure(section):
    assert "skipped" not in section, section.get("skipped")
    assert set(section["transports"]) == {"memq"} and "memq" in section["transports"]["memq"]
    assert section["duration_s"] == 1.0 and section["cpu_count"] > 0
    assert [c["rate_hz"] for c in section["cases"]] == list(bus_bench.RATES_HZ)
    for c in section["cases"]:
        assert c["transport"] == "memq"
        assert c["period_us"] == pytest.approx(1e6 / c["rate_hz"])
        assert c["exit_status"] in (0, 1), c  # 1: the robot lost (counted, reported)
        for key in ("load_average_before", "load_average_after"):
            assert len(c[key]) == 3 and all(math.isfinite(x) and x >= 0 for x in c[key])
        assert _positive(c["case_wall_s"])
        assert "latency_us" in c, c  # a run started
        for q in ("p50", "p99", "max"):
            assert _positive(c["latency_us"][q]), c["latency_us"]
        assert c["latency_us"]["p50"] <= c["latency_us"]["p99"] <= c["latency_us"]["max"]
        assert _positive(c["tick_us"]["p50"]) and _positive(c["tick_us"]["p99"])
        for key in ("tick_within_period", "latency_within_period"):
            assert 0.0 <= c[key] <= 1.0
        assert _positive(c["real_time_factor"]) and c["ticks"] > 0
        assert c["status_received"] > 0 and c["commands_sent"] > 0
        for key in ("status_late", "status_missing", "commands_withheld", "watchdog_stops"):
            assert isinstance(c[key], int) and c[key] >= 0
        assert isinstance(c["warnings"], list)
    json.dumps(section, allow_nan=False)  # what write_json accepts


def test_the_page_renders_the_bus_table_from_the_json(section, tmp_path):
    path = write_json(tmp_path / "bench_bus.json", {"provenance": provenance(), "bus": section})
    bus = json.loads(path.read_text())
    bench = json.loads((DOCS / "bench.json").read_text())
    page = benchmarks_markdown(bench, bus)
    assert "\n## The bus\n" in page and "[bench_bus.json](bench_bus.json)" in page
    rows = [line for line in page.splitlines() if line.startswith("| memq |")]
    assert len(rows) == len(section["cases"])
    for row, c in zip(rows, section["cases"], strict=True):
        cells = [x.strip() for x in row.strip("|").split("|")]
        assert len(cells) == 11, row
        assert cells[1] == f"{c['rate_hz']:g}"
        lat = c["latency_us"]
        assert cells[2] == f"{lat['p50']:.0f} / {lat['p99']:.0f} / {lat['max']:.0f}"
        assert cells[4] == f"{100 * c['tick_within_period']:.1f} %"
        assert cells[8] == f"{c['commands_sent']}"
        assert cells[10].startswith(f"{c['load_average_before'][0]:.2f} / ")
    assert bus["provenance"]["commit"][:10] in page
    assert bus_bench.bus_table(section, bus["provenance"]) in bus_markdown(bus)
    # The section of a whole `redres bench` run, inside its bench.json: the same rows.
    inside = benchmarks_markdown({**bench, "bus": section})
    assert "Measured in the same run" in inside and rows[0] in inside
    # No bus JSON and no section in bench.json: the page as before, without the bus.
    without = {k: v for k, v in bench.items() if k != "bus"}
    assert "## The bus" not in benchmarks_markdown(without)


def test_the_sentence_names_the_udp_figures():
    case = {
        "transport": "udpm",
        "rate_hz": 200.0,
        "latency_us": {"p50": 700.4, "p99": 2100.0},
        "tick_within_period": 0.995,
        "real_time_factor": 0.99,
        "load_average_before": [3.21, 2.0, 1.0],
    }
    data = {
        "provenance": {"date": "2026-12-22T08:00:00Z", "machine": {"cpu_count": 2}},
        "bus": {"cases": [case, {**case, "transport": "memq", "rate_hz": 1000.0}]},
    }
    sentence = bus_bench.bus_sentence(data, "../benchmarks.md#the-bus")
    assert "at 200 Hz" in sentence and "700 / 2100 us" in sentence and "99.5 %" in sentence
    assert "load 3.2" in sentence and "1000 Hz" not in sentence  # udpm only
    assert sentence.endswith("[the benchmarks](../benchmarks.md#the-bus).")


def test_the_committed_pages_are_generated_from_the_committed_json():
    assert (DOCS / "benchmarks.md").read_text() == benchmarks_page(DOCS)
    assert (DOCS / "howto" / "real_arm.md").read_text() == bus_sentence_page(DOCS)
