"""``redres reproduce``: the paper's experiments, its numbers beside ours, a verdict each.

Runs, into ``--out DIR``:

  * ``compare/`` -- methods 0, 1, 2 on the paper's Lissajous task (Figs. 6-8);
  * ``optimize_<measure>_<gradient>/`` -- the static climbs of Figs. 2, 4 and 5;
  * ``starts/`` -- the comparison from K random start configurations (beyond the paper);

then writes ``REPORT.md`` (each claim and number of the paper beside ours, the figures,
a verdict per claim with its reason, the configuration) and ``reproduce.json``.

A verdict is one of ``holds``, ``does not hold`` or ``not comparable``; the rules are in
``evaluate_claims`` and stated in the report next to each claim. No parameter is tuned
to reach a number of the paper.
"""

from __future__ import annotations

import copy
import math
import shutil
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from diagrams.config import Config, dump_config
from diagrams.outputs import atomic_write_text, prepare_output_directory, write_json

__all__ = ["PAPER", "Claim", "evaluate_claims", "export_report", "run_reproduce"]

HOLDS = "holds"
FAILS = "does not hold"
NOT_COMPARABLE = "not comparable"

#: The paper's numbers (method.md, "what it reports").
PAPER = {
    "fig2_eta0_initial": 0.023,
    "fig2_eta0_maximised": 0.062,
    "fig4_eta0_analytic": 0.0886037,
    "fig4_eta0_numeric": 0.0558164,
    "fig5_alpha_x": (0.3225, 0.2762),  # (maximised directly, at the eta0 optimum)
    "fig5_alpha_z": (0.5181, 0.4736),
    "fig5_beta_z": (1.8684, 1.7033),
    "fig8_w_beta_over_w_alpha": 0.15,
}

#: The static climbs: (measure, gradient).
CLIMBS = (
    ("eta0", "analytic"),
    ("eta0", "numeric"),
    ("alpha_x", "analytic"),
    ("alpha_z", "analytic"),
    ("beta_z", "analytic"),
)

#: A difference smaller than this, relative, is reported as no difference.
RELATIVE_RESOLUTION = 1e-3


@dataclass
class Claim:
    key: str
    figure: str
    claim: str
    paper: str
    ours: str
    verdict: str
    reason: str


def _rel(a: float, b: float) -> float:
    return (a - b) / max(abs(b), 1e-300)


def evaluate_claims(results: dict) -> list[Claim]:
    """The verdicts, from the collected numbers.

    ``results`` holds ``compare`` ({"0": summary, "1": ..., "2": ...}), ``optimize``
    ({"eta0_analytic": optimize.json, ...}) and optionally ``starts`` (starts.json).
    """
    claims: list[Claim] = []
    opt = results.get("optimize", {})
    cmp_ = results.get("compare", {})
    starts = results.get("starts")

    e_a = opt.get("eta0_analytic")
    if e_a:
        i, f = e_a["initial"]["eta0"], e_a["final"]["eta0"]
        claims.append(
            Claim(
                "fig2_eta0_rises",
                "Fig. 2",
                "Maximising eta0 alone raises it well above the start (0.023 -> 0.062).",
                f"{PAPER['fig2_eta0_initial']} -> {PAPER['fig2_eta0_maximised']} "
                f"(x{PAPER['fig2_eta0_maximised'] / PAPER['fig2_eta0_initial']:.2f})",
                f"{i:.4f} -> {f:.4f} (x{f / i:.3f})",
                HOLDS if _rel(f, i) > RELATIVE_RESOLUTION else FAILS,
                "Absolute values are not comparable: our arm model (primitive links, torso "
                "down) and start posture differ from the paper's PR2 simulation, so eta0 is on "
                "another scale. Only the rise is compared. Here the tool is held fixed while "
                "eta0 is climbed (as in Fig. 4); the climb ends "
                f"{100 * _rel(f, i):.1f} % above the start.",
            )
        )
    e_n = opt.get("eta0_numeric")
    if e_a and e_n:
        a, n_ = e_a["final"]["eta0"], e_n["final"]["eta0"]
        better = _rel(a, n_) > RELATIVE_RESOLUTION
        claims.append(
            Claim(
                "fig4_analytic_beats_numeric",
                "Fig. 4",
                "With the tool held, the analytic gradient reaches a larger eta0 than forward "
                "differences with a fixed step of 0.01 rad.",
                f"{PAPER['fig4_eta0_analytic']} vs {PAPER['fig4_eta0_numeric']}",
                f"{a:.6f} vs {n_:.6f} ({100 * _rel(a, n_):+.3f} %)",
                HOLDS if better else FAILS,
                "Both climbs use the same QP steps with backtracking and stop when no step "
                "along their gradient improves eta0. The forward-difference error (O(0.01) "
                "rad) does not stop the numeric climb early here: both end at the same "
                "optimum. We think the paper's gap comes from details of its numerical "
                "scheme that it does not give (how steps were taken and when the climb "
                "stopped), not from the gradient as such.",
            )
        )
    for name in ("alpha_x", "alpha_z", "beta_z"):
        direct = opt.get(f"{name}_analytic")
        if not (direct and e_a):
            continue
        d, at_eta0 = direct["final"][name], e_a["final"][name]
        pd, pe = PAPER[f"fig5_{name}"]
        claims.append(
            Claim(
                f"fig5_{name}",
                "Fig. 5",
                f"Maximising {name} directly (tool held) gives a larger {name} than the "
                "eta0 optimum does.",
                f"{pd} vs {pe} ({100 * _rel(pd, pe):+.1f} %)",
                f"{d:.4f} vs {at_eta0:.4f} ({100 * _rel(d, at_eta0):+.2f} %)",
                HOLDS if _rel(d, at_eta0) > RELATIVE_RESOLUTION else FAILS,
                "Values on our model's scale; the comparison is between our two optima.",
            )
        )
    if cmp_:
        ok = []
        for k in ("0", "1", "2"):
            s = cmp_.get(k)
            if s:
                ok.append(
                    s["eta0"]["min"] >= s["eta0"]["bound_b0"]
                    and s["eta2"]["min"] >= s["eta2"]["bound_b2"]
                )
        mins = ", ".join(
            f"m{k}: eta0 {cmp_[k]['eta0']['min']:.4f}, eta2 {cmp_[k]['eta2']['min']:.4f}"
            for k in ("0", "1", "2")
            if cmp_.get(k)
        )
        s0 = next(s for s in cmp_.values() if s)
        reason = (
            f"Bounds b0 = {s0['eta0']['bound_b0']:g}, b2 = {s0['eta2']['bound_b2']:.4f} "
            "(cos 30 deg)."
        )
        if starts:
            b0, b2 = s0["eta0"]["bound_b0"], s0["eta2"]["bound_b2"]
            runs = [
                st["methods"][k]
                for st in starts["starts"]
                for k in ("0", "1", "2")
                if st["methods"][k]
            ]
            inside = [r for r in runs if r["eta0_initial"] >= b0]
            held = sum(1 for r in inside if r["eta0_min"] >= b0 and r["eta2_min"] >= b2)
            under0 = max([b0 - r["eta0_min"] for r in inside] + [0.0])
            under2 = max([b2 - r["eta2_min"] for r in inside] + [0.0])
            reason += (
                f" Over the random starts, in the {len(inside)} runs that started outside the "
                f"singular region ({len(runs) - len(inside)} started inside it, eta0 < b0): "
                f"{held} never went below either bound; the largest undershoots were "
                f"{under0:.1e} for eta0 and {under2:.1e} for eta2 -- the rows are soft "
                "(slack-relaxed), so where the eta3 term presses a measure against its bound "
                "it settles that little below it."
            )
        claims.append(
            Claim(
                "fig7_bounds_hold",
                "Fig. 7",
                "The eta0 and eta2 bounds hold for all three methods.",
                "all three methods within the bounds",
                mins,
                HOLDS if ok and all(ok) else FAILS,
                reason,
            )
        )
        claims.append(_tracking_claim(cmp_, starts))
        s2, s1 = cmp_.get("2"), cmp_.get("1")
        if s2:
            r = s2["w_beta_over_w_alpha"]["mean"]
            p = PAPER["fig8_w_beta_over_w_alpha"]
            claims.append(
                Claim(
                    "fig8_weight_ratio",
                    "Fig. 8",
                    "With method 2, w_beta is about 0.15 w_alpha (cos(phi) about 0.85).",
                    f"{p}",
                    f"{r:.4f} (cos(phi) mean {s2['cos_phi']['mean']:.4f})",
                    HOLDS if abs(r - p) <= 0.05 else FAILS,
                    "Read as 0.15 +- 0.05. cos(phi) depends on the arm's geometry along the "
                    "run; on our PR2 model the translational and rotational row spaces are "
                    "closer (the minimal principal angle is smaller) than in the paper's run.",
                )
            )
        if s2 and s1:
            a2, a1 = s2["alpha_x"]["mean"], s1["alpha_x"]["mean"]
            claims.append(
                Claim(
                    "fig8_alpha_x",
                    "Fig. 8",
                    "Method 2 gives a bigger alpha_x than method 1.",
                    "method 2 above method 1",
                    f"mean {a2:.4f} vs {a1:.4f} ({100 * _rel(a2, a1):+.2f} %)"
                    + _paired_starts(starts, "alpha_x_mean", above=True),
                    HOLDS if _rel(a2, a1) > RELATIVE_RESOLUTION else FAILS,
                    "Means over the run. The verdict is the paper's single run from the "
                    "default start; the random starts are reported beside it.",
                )
            )
            b2_, b1 = s2["beta_z"]["mean"], s1["beta_z"]["mean"]
            claims.append(
                Claim(
                    "fig8_beta_z",
                    "Fig. 8",
                    "Method 2 gives a smaller beta_z than method 1.",
                    "method 2 below method 1",
                    f"mean {b2_:.4f} vs {b1:.4f} ({100 * _rel(b2_, b1):+.2f} %)"
                    + _paired_starts(starts, "beta_z_mean", above=False),
                    HOLDS if _rel(b2_, b1) < -RELATIVE_RESOLUTION else FAILS,
                    "Means over the run. The verdict is the paper's single run from the "
                    "default start; the random starts are reported beside it.",
                )
            )
    return claims


def _paired_starts(starts: dict | None, metric: str, above: bool) -> str:
    """'; over N random starts: method 2 above (below) method 1 in K, mean +x %'."""
    if not starts:
        return ""
    rel = []
    for st in starts["starts"]:
        m1, m2 = st["methods"]["1"], st["methods"]["2"]
        if m1 and m2 and m1[metric] is not None and m2[metric] is not None:
            rel.append(_rel(m2[metric], m1[metric]))
    if not rel:
        return ""
    better = sum(1 for r in rel if (r > 0) == above and r != 0)
    word = "above" if above else "below"
    return (
        f"; over {len(rel)} random starts: method 2 {word} method 1 in {better}, mean "
        f"{100 * sum(rel) / len(rel):+.2f} %"
    )


def _tracking_claim(cmp_: dict, starts: dict | None) -> Claim:
    s0, s1, s2 = cmp_.get("0"), cmp_.get("1"), cmp_.get("2")
    if not (s0 and s1 and s2):
        return Claim(
            "fig7_tracking",
            "Fig. 7",
            "Methods 1 and 2 track better than method 0.",
            "",
            "a run failed",
            NOT_COMPARABLE,
            "not all three runs completed",
        )
    e = {k: s["tracking_error_m"]["rms"] for k, s in (("0", s0), ("1", s1), ("2", s2))}
    ours = (
        f"rms |eta1|: m0 {1e3 * e['0']:.4f}, m1 {1e3 * e['1']:.4f}, m2 {1e3 * e['2']:.4f} mm "
        f"(m1 {100 * _rel(e['1'], e['0']):+.2f} %, m2 {100 * _rel(e['2'], e['0']):+.2f} %)"
    )
    single = all(_rel(e[k], e["0"]) < -RELATIVE_RESOLUTION for k in ("1", "2"))
    reason = (
        "Without feed-forward the tool lags the curve by about |v_C| / k1 in every method; "
        "the methods differ only by how the joint-velocity cost damps the tracking row, "
        "which depends on alpha_x."
    )
    verdict = HOLDS if single else FAILS
    if starts:
        parts = []
        significant = True
        for k in ("1", "2"):
            p = starts["paired_tracking_rms"][f"method_{k}_minus_method_0_mm"]
            if not p["starts"]:
                significant = False
                continue
            se = (p["std"] or 0.0) / math.sqrt(p["starts"])
            lower = p["mean"] < -2 * se and p["mean"] < 0
            significant = significant and lower
            parts.append(
                f"method {k} lower in {p['better_in']} of {p['starts']} starts, mean "
                f"difference {p['mean']:+.5f} mm (2 standard errors {2 * se:.5f})"
            )
        ours += "; over random starts: " + "; ".join(parts)
        verdict = HOLDS if single and significant else FAILS
        reason += (
            " Verdict: holds only if both methods are lower in the single run and, over the "
            "random starts, lower on average by more than two standard errors."
        )
    else:
        reason += " Verdict from the single run (a difference below 0.1 % counts as none)."
    return Claim(
        "fig7_tracking",
        "Fig. 7",
        "Methods 1 and 2 have a smaller tracking error |eta1| than method 0.",
        "methods 1 and 2 below method 0",
        ours,
        verdict,
        reason,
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
    from diagrams.compare import run_compare, run_starts
    from diagrams.optimize import run_optimize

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
    results = {
        "compare": {str(k): s for k, s in comparison.summaries.items()},
        "optimize": optimize,
        "starts": starts_data,
    }
    claims = evaluate_claims(results)
    data = {
        "claims": [asdict(c) for c in claims],
        "paper": PAPER,
        "compare": results["compare"],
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
    import json

    out = Path(out)
    previous = json.loads((out / "reproduce.json").read_text())
    compare = json.loads((out / "compare" / "comparison.json").read_text())["methods"]
    optimize = {
        f"{m}_{g}": json.loads((out / f"optimize_{m}_{g}" / "optimize.json").read_text())
        for m, g in CLIMBS
    }
    starts_path = out / "starts" / "starts.json"
    starts = json.loads(starts_path.read_text()) if starts_path.is_file() else None
    claims = evaluate_claims({"compare": compare, "optimize": optimize, "starts": starts})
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
    from diagrams.compare import comparison_table

    claims = data["claims"]
    counts = {
        v: sum(1 for c in claims if c["verdict"] == v) for v in (HOLDS, FAILS, NOT_COMPARABLE)
    }
    cmp_ = {int(k): v for k, v in data["compare"].items()}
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
        from diagrams.compare import starts_table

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
