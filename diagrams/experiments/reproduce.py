"""``redres reproduce``: the paper's experiments, its numbers beside ours, a verdict each.

Runs, into ``--out DIR``:

  * ``compare/`` -- methods 0, 1, 2 on the paper's Lissajous task (Figs. 6-8);
  * ``optimize_<measure>_<gradient>/`` -- the static climbs of Figs. 2, 4 and 5;
  * ``starts/`` -- the comparison from K random start configurations (beyond the paper);

then writes ``REPORT.md`` (each claim and number of the paper beside ours, the figures,
a verdict per claim with its reason, the configuration) and ``reproduce.json``.

A verdict is one of ``holds``, ``does not hold`` or ``not comparable``; the rules are in
``diagrams.experiments.claims`` (one function per claim) and stated in the report next
to each claim. No parameter is tuned to reach a number of the paper.
"""

from __future__ import annotations

import copy
import json
import shutil
import time
from dataclasses import asdict
from pathlib import Path

from redres.diagrams.config import Config, dump_config
from redres.diagrams.experiments.claims import (
    FAILS,
    HOLDS,
    NOT_COMPARABLE,
    PAPER,
    Results,
    evaluate_claims,
)
from redres.diagrams.experiments.compare import (
    comparison_table,
    run_compare,
    run_starts,
    starts_table,
)
from redres.diagrams.experiments.optimize import run_optimize
from redres.diagrams.experiments.outputs import (
    atomic_write_text,
    prepare_output_directory,
    write_json,
)
from redres.diagrams.summary import RunSummary

__all__ = ["CLIMBS", "export_report", "rebuild_report", "run_reproduce"]

#: The static climbs: (measure, gradient).
CLIMBS = (
    ("eta0", "analytic"),
    ("eta0", "numeric"),
    ("alpha_x", "analytic"),
    ("alpha_z", "analytic"),
    ("beta_z", "analytic"),
)


# ------------------------------------------------------------------------ run
def run_reproduce(
    config: Config,
    out: Path,
    jobs: int,
    starts: int = 20,
    starts_duration: float | None = None,
    seed: int = 0,
    record: bool = True,
    force: bool = False,
) -> dict:
    """Every experiment, then REPORT.md and reproduce.json in ``out``."""
    out = prepare_output_directory(out, force)
    started = time.perf_counter()
    timings = {}

    t = time.perf_counter()
    comparison = run_compare(config, out / "compare", jobs, record=record, force=True)
    timings["compare_s"] = time.perf_counter() - t
    optimize = {}
    t = time.perf_counter()
    for measure, gradient in CLIMBS:
        d = out / f"optimize_{measure}_{gradient}"
        d.mkdir(parents=True, exist_ok=True)
        r = run_optimize(config, measure, gradient, 0.01, d)
        optimize[f"{measure}_{gradient}"] = r.to_json()
    timings["optimize_s"] = time.perf_counter() - t
    starts_data = None
    if starts > 0:
        t = time.perf_counter()
        c = copy.deepcopy(config)
        if starts_duration is not None:
            c.simulation.duration = starts_duration
        starts_data = run_starts(c, out / "starts", starts, seed, jobs, force=True)
        timings["starts_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - started
    compare = {str(k): s for k, s in comparison.summaries.items()}
    claims = evaluate_claims(Results(compare, optimize, starts_data))
    data = {
        "claims": [asdict(c) for c in claims],
        "paper": PAPER,
        "compare": {k: None if s is None else s.to_json() for k, s in compare.items()},
        "optimize": {k: {kk: v[kk] for kk in v if kk != "history"} for k, v in optimize.items()},
        "starts": None
        if starts_data is None
        else {
            k: starts_data[k]
            for k in ("count", "seed", "duration_s", "statistics", "paired_tracking_rms")
        },
        "timings_s": timings,
        "complete": comparison.complete and (starts_data is None or starts_data["complete"]),
    }
    write_json(out / "reproduce.json", data)
    atomic_write_text(out / "REPORT.md", report_markdown(config, data, out))
    return data


def rebuild_report(config: Config, out: Path) -> dict:
    """REPORT.md and reproduce.json again from the outputs of an earlier run in ``out``
    (e.g. after the claims' wording changed), without running anything."""
    out = Path(out)
    previous = json.loads((out / "reproduce.json").read_text())
    methods = json.loads((out / "compare" / "comparison.json").read_text())["methods"]
    compare = {k: None if s is None else RunSummary.from_json(s) for k, s in methods.items()}
    optimize = {
        f"{m}_{g}": json.loads((out / f"optimize_{m}_{g}" / "optimize.json").read_text())
        for m, g in CLIMBS
    }
    starts_path = out / "starts" / "starts.json"
    starts = json.loads(starts_path.read_text()) if starts_path.is_file() else None
    claims = evaluate_claims(Results(compare, optimize, starts))
    data = {**previous, "claims": [asdict(c) for c in claims]}
    write_json(out / "reproduce.json", data)
    atomic_write_text(out / "REPORT.md", report_markdown(config, data, out))
    return data


def _cell(text: str) -> str:
    """Table cell text: a '|' would end the cell."""
    return str(text).replace("|", "\\|")


def _claims_table(claims: list[dict]) -> str:
    lines = ["| | claim | paper | ours | verdict |", "|---|---|---|---|---|"]
    for c in claims:
        cells = [c["figure"], c["claim"], c["paper"], c["ours"], f"**{c['verdict']}**"]
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    return "\n".join(lines)


def _full(data: dict, config: Config) -> bool:
    starts = data.get("starts")
    return bool(starts) and starts["duration_s"] >= config.simulation.duration


def report_markdown(config: Config, data: dict, out: Path) -> str:
    claims = data["claims"]
    counts = {
        v: sum(1 for c in claims if c["verdict"] == v) for v in (HOLDS, FAILS, NOT_COMPARABLE)
    }
    cmp_ = {
        int(k): None if v is None else RunSummary.from_json(v) for k, v in data["compare"].items()
    }
    lines = [
        "# Reproducing *Reactive Task-oriented Redundancy Resolution using Constraint-Based "
        "Programming*",
        "",
        f"Generated by `redres reproduce{' --full' if _full(data, config) else ''}`. "
        f"{counts[HOLDS]} claims hold, {counts[FAILS]} do "
        f"not, {counts[NOT_COMPARABLE]} are not comparable. Wall time "
        f"{data['timings_s']['total_s']:.0f} s on this machine.",
        "",
        "What differs from the paper, by construction: the arm is our PR2 left-arm model "
        "(public kinematics, primitive links, torso fixed at 0.0 m), simulated in Drake in "
        f"`{config.simulation.mode}` mode; the gains, bounds, slack and joint weights the "
        "paper does not give are ours (reasons in `diagrams/config.py`); the QP is solved "
        "by OSQP, not Gurobi. Absolute values of eta0 and the ratios are on our model's "
        "scale, so the claims are compared as the paper states them (which is larger, "
        "which holds), with both numbers shown.",
        "",
        "## The claims",
        "",
        _claims_table(claims),
        "",
        "### Why, claim by claim",
        "",
    ]
    for c in claims:
        lines.append(f"* **{c['figure']} — {c['verdict']}.** {c['claim']} {c['reason']}")
    lines += [
        "",
        "## The tracing task (Figs. 6-8)",
        "",
        f"One closed Lissajous curve ({config.simulation.duration:g} s) per method, from the "
        "same start, in parallel processes.",
        "",
        comparison_table(cmp_),
        "![Fig. 6](compare/fig6_trajectory.png)",
        "",
        "![Fig. 7](compare/fig7_constraints.png)",
        "",
        "![Fig. 8](compare/fig8_ratios.png)",
        "",
        "## The static experiments (Figs. 2, 4, 5)",
        "",
        "From the start posture, with the tool tip held (hard equality row), QP steps climb "
        "one measure until no step improves it (`redres optimize`).",
        "",
        "| climb | gradient | start | final | eta0 | alpha_x | alpha_z | beta_z | steps | "
        "tool held within [mm] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in data["optimize"].values():
        f = r["final"]
        lines.append(
            f"| {r['measure']} | {r['gradient']} | {r['initial'][r['measure']]:.5f} | "
            f"{f[r['measure']]:.5f} | {f['eta0']:.4f} | {f['alpha_x']:.4f} | "
            f"{f['alpha_z']:.4f} | {f['beta_z']:.4f} | {r['iterations']} "
            f"({r['stopped_because']}) | {1e3 * r['tool_displacement_m']:.4f} |"
        )
    lines.append("")
    for key in data["optimize"]:
        lines += [f"![{key}](optimize_{key}/posture.png)", ""]
    if data.get("starts"):
        s = data["starts"]
        lines += [
            "## Beyond the paper: many starts",
            "",
            f"The comparison from {s['count']} random start configurations (Drake IK puts "
            f"the tool on the curve's start with z_T within 10 deg of the normal; seed "
            f"{s['seed']}), {s['duration_s']:g} s each.",
            "",
            starts_table({**s, "starts": []}),
            "![starts](starts/starts.png)",
            "",
        ]
    lines += [
        "## Configuration",
        "",
        "```yaml",
        dump_config(config).rstrip(),
        "```",
        "",
        "Timings [s]: " + ", ".join(f"{k} {v:.0f}" for k, v in data["timings_s"].items()),
        "",
    ]
    return "\n".join(lines)


def export_report(src: Path, dst: Path) -> list[Path]:
    """Copies REPORT.md, the JSON summaries and the figures (not the logs or recordings)
    of a reproduce run from ``src`` to ``dst``, keeping the relative paths."""
    src, dst = Path(src), Path(dst)
    copied = []
    for path in sorted(src.rglob("*")):
        if (
            path.is_file()
            and path.suffix in (".md", ".png", ".json")
            and "start_" not in str(path.relative_to(src))
        ):
            target = dst / path.relative_to(src)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(path, target)
            copied.append(target)
    return copied
