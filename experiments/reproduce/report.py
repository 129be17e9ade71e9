"""REPORT.md from reproduce.json's data: the header and the rule, the claims and why,
what the run leaves to ``--full``, the conditions, the tracing task and the static
experiments from the default start, Fig. 4's readings, the random starts, the
configuration. Every number from the data; the figures it shows: ``figures``."""

from __future__ import annotations

import numpy as np

from redres.diagrams.config import Config, dump_config
from redres.diagrams.summary import RunSummary
from redres.experiments.compare import comparison_table, label, starts_table
from redres.experiments.reproduce.claims import (
    DIRECTION_ONLY,
    INCONCLUSIVE,
    NEGLIGIBLE,
    NOT_COMPARABLE,
    NOT_REPRODUCED,
    OPPOSITE,
    PAPER_RELATIVE,
    REPRODUCED,
    VERDICTS,
    rule_text,
)
from redres.experiments.reproduce.fig7 import fig7_paragraph, tolerance_text
from redres.experiments.reproduce.judge import fig4_finals, study_runs
from redres.experiments.reproduce.settings import CLIMBS, FIG4_READINGS, PEERS, climb_key

__all__ = ["INTERRUPTED_NOTE", "report_markdown"]

#: The paper's relative effect of Fig. 4 (analytic against numeric).
PAPER_RELATIVE_FIG4 = PAPER_RELATIVE["fig4_analytic_beats_numeric"]


def _cell(text) -> str:
    return str(text).replace("|", "\\|")


def _claims_table(claims: list[dict], other: list[dict] | None = None) -> str:
    """The main table; with ``other`` (the same claims in the force formulation), a second
    verdict column."""
    by_key = {c["key"]: c for c in other or []}
    force = " | verdict, force formulation" if by_key else ""
    lines = [
        f"| | claim | paper | ours | ε | verdict | formulation{force} |",
        "|---|---|---|---|---|---|---" + ("|---" if by_key else "") + "|",
    ]
    for c in claims:
        if c["key"] == "fig8_weight_ratio":
            eps = "[0.10, 0.20]"
        else:
            eps = "tolerance" if c.get("margin") is None else f"{100 * c['margin']:.3g} %"
        cells = [
            c["figure"],
            c["claim"],
            c["paper"],
            c["ours"],
            eps,
            f"**{c['verdict']}**",
            c.get("formulation", "velocity"),
        ]
        if by_key:
            o = by_key.get(c["key"])
            n = "" if o is None or o.get("effect") is None else f" (n = {o['effect']['n']})"
            cells.append("-" if o is None else f"**{o['verdict']}**{n}")
        lines.append("| " + " | ".join(_cell(x) for x in cells) + " |")
    return "\n".join(lines)


def _conditions_section(data: dict) -> list[str]:
    if not data["settings"].get("conditions", True):
        return [
            "## Under which conditions",
            "",
            "Not run here: `redres reproduce --conditions` adds the conditions study (one "
            "parameter the paper does not give changed at a time, 6 starts each, the force "
            "formulation's column of the claims), `--full` its finer grid.",
            "",
        ]
    study = data["conditions"]["claims"]
    names = list(data["data"]["conditions"])
    short = {
        REPRODUCED: "rep",
        DIRECTION_ONLY: "dir",
        NEGLIGIBLE: "negl",
        OPPOSITE: "opp",
        NOT_REPRODUCED: "no",
        INCONCLUSIVE: "?",
        NOT_COMPARABLE: "n/c",
    }
    lines = [
        "## Under which conditions",
        "",
        f"Each condition changes one parameter the paper does not give (or the start "
        f"posture) and runs the tracing task from the first {data['settings']['condition_starts']}"
        " random starts, methods 0, 1 and 2, judged by the same rule (the static climbs only "
        "where the start posture changes). Cells: rep (reproduced) / dir (direction only) / "
        "negl (negligible) / opp (opposite) / no (not reproduced) / ? (inconclusive) / n/c "
        "(not comparable).",
        "",
        "| claim | " + " | ".join(_cell(n) for n in names) + " | reproduced in |",
        "|---" * (len(names) + 2) + "|",
    ]
    for key, s in study.items():
        cells = [short[s["verdicts"][n]] if n in s["verdicts"] else "-" for n in names]
        lines.append(f"| {key} | " + " | ".join(cells) + f" | {s['reproduced']} of {s['of']} |")
    lines.append("")
    all_hold = [
        n
        for n in names
        if all(s["verdicts"].get(n, REPRODUCED) == REPRODUCED for s in study.values())
    ]
    if all_hold:
        lines.append(
            "**A setting in which every claim is reproduced at once:** " + ", ".join(all_hold) + "."
        )
    else:
        counts = {
            n: sum(1 for s in study.values() if s["verdicts"].get(n) == REPRODUCED) for n in names
        }
        best = max(counts.values())
        lines.append(
            "**No setting of this grid reproduces every claim at once.** The most claims "
            f"are reproduced ({best} of {len(study)}) in: "
            + ", ".join(n for n, c in counts.items() if c == best)
            + "."
        )
    lines += ["", *fig7_paragraph(data), ""]
    lines += ["", *_mechanism(data), "", *_dependence(data), ""]
    for key in study:
        lines += [f"![{key}](conditions/{key}.png)", ""]
    return lines


def _dependence(data: dict) -> list[str]:
    """Which verdicts change with the solver's precision and with the measure point, each
    against the base on the same starts."""
    study = data["conditions"]["claims"]
    names = list(data["data"]["conditions"])
    lines = []

    def changed(name):
        return [
            f"{key} ({s['verdicts']['base']} → {s['verdicts'][name]})"
            for key, s in study.items()
            if name in s["verdicts"] and s["verdicts"].get("base") != s["verdicts"][name]
        ]

    if "solver=precise" in names:
        c = changed("solver=precise")
        lines.append(
            "**Depends on the solver:** with OSQP at eps 1e-7, polishing and the termination "
            "checked every iteration (solver=precise), "
            + (("the verdicts that change: " + "; ".join(c) + ".") if c else "no verdict changes.")
        )
    for name in names:
        if not name.startswith("measure_point="):
            continue
        c = changed(name)
        ratio = study.get("fig8_weight_ratio", {})
        e, e0 = ratio.get("effects", {}).get(name), ratio.get("effects", {}).get("base")
        said = ""
        if e and e0 and e["mean"] is not None and e0["mean"] is not None:
            said = (
                f" Fig. 8's w_beta / w_alpha: mean {e0['mean']:.3f} at the tool tip "
                f"({ratio['verdicts']['base']}), {e['mean']:.3f} here "
                f"({ratio['verdicts'][name]}; the paper's 0.15)."
            )
        lines += [
            "",
            f"**Where J is taken ({name}):** "
            + (("the verdicts that change: " + "; ".join(c) + ".") if c else "no verdict changes.")
            + said,
        ]
    return lines


def _mechanism(data: dict) -> list[str]:
    """What the runs say about why tracking changes with the tracking slack weight w1:
    the effect of methods 1 and 2 on the rms tracking error, and the largest tracking
    slack, per w1."""
    d = data["data"]
    rows = []
    for name, params in d["conditions"].items():
        w1 = params.get("controller.w1")
        if name != "base" and (w1 is None or len(params) > 1):
            continue
        runs = study_runs(d, name)[: data["settings"]["condition_starts"]]
        eff = data["conditions"]["claims"].get("fig7_tracking_method_1", {}).get("effects", {})
        e = eff.get(name)
        slack = [r["0"]["nu1_norm_max"] for r in runs if r.get("0")]
        slack1 = [r["1"]["nu1_norm_max"] for r in runs if r.get("1")]
        rms0 = [r["0"]["tracking_error_rms_mm"] for r in runs if r.get("0")]
        rows.append((w1 if w1 is not None else 1e7, name, e, slack, slack1, rms0))
    if len(rows) < 2:
        return []
    rows.sort(key=lambda r: r[0])
    lines = [
        "**Mechanism (the tracking slack).** The tracking row is an equality relaxed by a "
        "slack nu1 with the cost w1 |nu1|^2. The eta3 term of methods 1 and 2 pushes qdot "
        "along the task measure's gradient; where that push has a component the tracking row "
        "resists, the optimum trades w1 |nu1|^2 against it, so the softer the row (small w1), "
        "the more of the push ends up as tracking error. The runs:",
        "",
        "| w1 | method 1 - method 0, rms [mm] (95 % CI) | max \\|nu1\\| method 0 / 1 [m/s] | "
        "rms method 0 [mm] |",
        "|---|---|---|---|",
    ]
    for w1, _, e, slack, slack1, rms0 in rows:
        ci = "n/a" if not e or e["ci95"] is None else f"{e['ci95'][0]:+.3g} … {e['ci95'][1]:+.3g}"
        mean = "n/a" if not e or e["mean"] is None else f"{e['mean']:+.4g}"
        lines.append(
            f"| {w1:g} | {mean} ({ci}) | {max(slack, default=0):.2e} / "
            f"{max(slack1, default=0):.2e} | {np.mean(rms0) if rms0 else float('nan'):.4f} |"
        )
    return lines


def _diffik_reading(data: dict) -> list[str]:
    """DiffIK and the peers beside the paper's controller, on the random starts."""
    stats = data["starts"]["statistics"]
    others = [k for k in ("diffik", *PEERS) if k in stats]
    if not others:
        return []

    def m(k, name):
        s = stats[k][name]
        return "n/a" if s["mean"] is None else f"{s['mean']:.4g}"

    cmp_ = {k: v for k, v in data["compare"].items() if v is not None}
    tick = {k: 1e6 * s["wall_time_s"] / s["ticks"] for k, s in cmp_.items() if s.get("ticks")}
    shown = ["2", *others]
    lines = [
        "**DiffIK and the peers beside the paper's controller** (illustration, no verdict: "
        "means over the random starts; wall time per tick from the single runs above):",
        "",
        "| | " + " | ".join(label(_method_key(k)) for k in shown) + " |",
        "|---" * (len(shown) + 1) + "|",
    ]
    for name, what in (
        ("tracking_error_rms_mm", "tracking error rms [mm]"),
        ("eta0_min", "eta0 min (singular region: b0)"),
        ("eta2_min", "eta2 min (cone: b2)"),
        ("alpha_x_mean", "alpha_x mean [m/rad]"),
        ("beta_z_mean", "beta_z mean"),
        ("fallback_ticks", "fallback ticks"),
    ):
        lines.append(f"| {what} | " + " | ".join(m(k, name) for k in shown) + " |")
    if all(k in tick for k in shown):
        lines.append("| wall per tick [us] | " + " | ".join(f"{tick[k]:.0f}" for k in shown) + " |")
    b0 = data["data"]["bounds"]["base"]["b0"]
    runs = data["data"]["runs"]["base"]
    below = {k: sum(1 for s in runs if s.get(k) and s[k]["eta0_min"] < b0) for k in others}
    counts = ", ".join(f"{label(_method_key(k))} in {n}" for k, n in below.items())
    lines += [
        "",
        f"DiffIK and the peers have no singular-region row: their eta0 went below b0 = {b0:g} "
        f"({counts} of the {data['starts']['count']} starts; the QP's rows keep the paper's "
        "methods above it). They hold z_T on the cone's axis (DiffIK an equality; the peers "
        "a cost, the rotation about z_C free) where the paper's rows allow 30 degrees, and "
        "they have no task measure, so their ratios are where the posture drifts.",
    ]
    return lines


def _fig4_section(data: dict) -> list[str]:
    """The section on Fig. 4's readings (none when no condition climbed them all); its
    figure: ``figures.draw_fig4_readings``."""
    finals = fig4_finals(data)
    if not finals:
        return []
    lines = [
        "## Fig. 4's readings and the local optima",
        "",
        '"A numerical method with a fixed step size of 0.01" read three ways beside the '
        "analytic climb (optimize.NUMERIC_METHODS); the relative gap is (analytic − reading) "
        "/ reading per start (the paper's: +59 %).",
        "",
        "| condition | reading | starts | final eta0 median (min … max) | gap mean | gap max | "
        "starts with gap > 10 % |",
        "|---|---|---|---|---|---|---|",
    ]
    verdict = []
    for name, f in finals.items():
        a = np.asarray(f["eta0_analytic"])
        for k, what in FIG4_READINGS.items():
            v = np.asarray(f[k])
            gap = (a - v) / np.abs(v)
            gaps = "" if k == "eta0_analytic" else f"{100 * gap.mean():+.3g} %"
            top = "" if k == "eta0_analytic" else f"{100 * gap.max():+.3g} %"
            big = "" if k == "eta0_analytic" else f"{int(np.sum(gap > 0.1))}"
            lines.append(
                f"| {name} | {what} | {v.size} | {np.median(v):.4f} ({v.min():.4f} … "
                f"{v.max():.4f}) | {gaps} | {top} | {big} |"
            )
        optima = sorted({float(f"{x:.3g}") for x in a})
        g_climb = np.abs((a - np.asarray(f["eta0_numeric"])) / np.asarray(f["eta0_numeric"]))
        others = ("eta0_fixed_step", "eta0_coordinate")
        g_other = [(a - np.asarray(f[k])) / np.asarray(f[k]) for k in others]
        paper_size = sum(int(np.sum(g >= PAPER_RELATIVE_FIG4 / 2)) for g in g_other)
        verdict.append(
            f"In {name}, the forward-difference climb ends within {100 * g_climb.max():.2g} % of "
            f"the analytic climb from every start, while the analytic climb alone ends in "
            f"{len(optima)} optima ({', '.join(f'{x:g}' for x in optima)}); the fixed-step and "
            f"coordinate readings end at least half the paper's gap below it in {paper_size} of "
            f"{2 * a.size} climbs."
        )
    lines += ["", *verdict, ""]
    if all(
        np.max(np.abs(np.subtract(f["eta0_analytic"], f["eta0_numeric"])))
        < 0.01 * np.min(f["eta0_numeric"])
        for f in finals.values()
    ):
        lines += [
            "**So the paper's 0.0886 vs 0.0558 is not a gradient-accuracy effect here:** the "
            "forward-difference gradient climbs to the analytic one's optimum; a gap of that "
            "size arises only where a reading stops early (fixed steps that overshoot, single "
            "joint moves that cannot follow a ridge) or in another local optimum.",
            "",
        ]
    lines += ["![Fig. 4's readings](climbs/fig4_readings.png)", ""]
    return lines


def _method_key(k: str):
    return int(k) if k.isdigit() else k


#: REPORT.md's note on a reproduction stopped by Ctrl-C.
INTERRUPTED_NOTE = (
    "**Interrupted (Ctrl-C):** the jobs that had not finished are missing (each claim is "
    "judged on the runs that finished), and no figure was drawn, so that the command "
    "returned at once; `redres reproduce --report-only --out DIR` draws the conditions' "
    "figures and Fig. 4's readings from this reproduce.json."
)


def report_markdown(config: Config, data: dict) -> str:
    """REPORT.md: the header and the rule, the claims and why, the conditions, the tracing
    task and the static experiments from the default start, Fig. 4's readings, the random
    starts, the configuration."""
    lines = _report_header(config, data)
    if not data.get("complete", True):
        lines[4:4] = [INTERRUPTED_NOTE, ""]  # after the title and the line that dates it
    lines += _report_claims(data)
    lines += _left_to_full_section(data)
    lines += ["", *_conditions_section(data)]
    lines += _report_tracing(config, data)
    lines += _report_static(data)
    lines += _fig4_section(data)
    lines += _report_starts_and_config(config, data)
    return "\n".join(lines)


def _report_header(config: Config, data: dict) -> list[str]:
    claims = data["claims"]
    counts = {v: sum(1 for c in claims if c["verdict"] == v) for v in VERDICTS}
    tally = ", ".join(f"{n} {v}" for v, n in counts.items() if n)
    p = data["provenance"]
    st = data["settings"]
    return [
        "# Reproducing *Reactive Task-oriented Redundancy Resolution using Constraint-Based "
        "Programming*",
        "",
        f"Generated by `redres reproduce` at commit {p['commit'][:10]}"
        f"{' (dirty tree)' if p['dirty'] else ''} on {p['date']} ({p['machine']['cpu_count']} "
        f"cores, Drake {p['versions'].get('drake')}), from `reproduce.json`. "
        f"Verdicts: {tally or 'none'}. Wall time "
        f"{data['timings_s']['total_s']:.0f} s." + _judged_again(data),
        "",
        "What differs from the paper, by construction: the arm is our PR2 left-arm model "
        "(public kinematics, primitive links, torso fixed at 0.0 m), simulated in Drake in "
        f"`{config.simulation.mode}` mode; the gains, bounds, slack and joint weights the "
        "paper does not give are ours (reasons in `systems/qp_controller.py`); the QP is "
        "solved by OSQP, not Gurobi. Absolute values of eta0 and the ratios are on our "
        "model's scale, so the claims are compared as the paper states them (which is "
        "larger, which holds).",
        "",
        rule_text(),
        "",
        f"The comparative claims are judged over {st['starts']} random start postures (the "
        f"static claims over the first {st['climb_starts']}). Tracing runs from the starts "
        f"last {st['starts_duration_s']:g} s; climbs stop at {st['climb_iterations']} steps at "
        "most (reported where reached)." + _study_duration(st),
        "",
        tolerance_text(data["data"]["bounds"]["base"]),
        "",
    ]


def _undecided(c: dict) -> str:
    """Why the rule could not decide a claim on these runs (inconclusive, not comparable)."""
    e = c.get("effect") or {}
    n = e.get("n", 0)
    rel = (e.get("relative") or {}).get("ci95")
    if c["verdict"] == NOT_COMPARABLE:
        return f"{n} usable starts, fewer than the rule's 3"
    if c["kind"] == "value":
        ci = e.get("ci95")
        return (
            "the 95 % interval of the mean "
            + (
                "is undefined"
                if ci is None
                else f"({ci[0]:.4g} … {ci[1]:.4g}) meets the range's edge"
            )
            + f" over {n} starts"
        )
    p = c.get("p_adjusted")
    text = f"over {n} starts the direction test's p (Holm) is {p:.2g}" if p is not None else ""
    if rel is not None:
        text += f" and the interval of r ({100 * rel[0]:+.3g} % … {100 * rel[1]:+.3g} %) "
        text += "is neither inside ±ε nor clear of zero"
    return text


def _left_to_full_section(data: dict) -> list[str]:
    st = data["settings"]
    left = st.get("left_to_full") or []
    if not left:
        return []
    lines = [
        "",
        "## What this run leaves to `--full`",
        "",
        "This is the default reproduction (`redres reproduce`, minutes on 2 cores): the same "
        "claims, judged by the same rule, on less data. `redres reproduce --full` (about 1.5 h "
        "on 2 cores; its report: docs/reproduce/REPORT.md) adds: " + "; ".join(left) + ".",
    ]
    undecided = [c for c in data["claims"] if c["verdict"] in (INCONCLUSIVE, NOT_COMPARABLE)]
    if undecided:
        lines += [
            "",
            "Claims these runs cannot decide (the rule says so; `--full`'s runs judge them):",
            "",
            *(f"* **{c['key']}** — {c['verdict']}: {_undecided(c)}." for c in undecided),
        ]
    return lines


def _report_claims(data: dict) -> list[str]:
    claims = data["claims"]
    st = data["settings"]
    lines = [
        "## The claims",
        "",
        _claims_table(claims, data.get("claims_other_formulation")),
        "",
    ]
    if data.get("claims_other_formulation"):
        lines += [
            "The last column judges the same claims in the force formulation: the tracing "
            "claims on the runs of the condition formulation=force (its starts: the first "
            f"{st['condition_starts']}), the static ones (no eta3 in them) on the same "
            "climbs.",
            "",
        ]
    lines += ["### Why, claim by claim", ""]
    for c in claims:
        lines.append(
            f"* **{c['figure']} ({c['key']}) — {c['verdict']}.** {c['claim']} {c['reason']}"
        )
    return lines


def _report_tracing(config: Config, data: dict) -> list[str]:
    cmp_ = {k: None if v is None else RunSummary.from_json(v) for k, v in data["compare"].items()}
    cmp_ = {(int(k) if k.isdigit() else k): v for k, v in cmp_.items()}
    return [
        "## The tracing task (Figs. 6-8), from the default start",
        "",
        f"One run of {data['settings'].get('compare_duration_s', config.simulation.duration):g}"
        " s per method, the paper's three, "
        "Drake's DiffIK and the peers (illustration; the verdicts above rest on the random "
        "starts).",
        "",
        comparison_table(cmp_),
        "![Fig. 6](compare/fig6_trajectory.png)",
        "",
        "![Fig. 7](compare/fig7_constraints.png)",
        "",
        "![Fig. 8](compare/fig8_ratios.png)",
        "",
        *_diffik_reading(data),
        "",
    ]


def _report_static(data: dict) -> list[str]:
    lines = [
        "## The static experiments (Figs. 2, 4, 5), from the default start",
        "",
        "| climb | gradient | start | final | eta0 | alpha_x | alpha_z | beta_z | steps | "
        "tool held within [mm] |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, r in data["optimize"].items():
        if r is None:
            lines.append(f"| {key} | failed | | | | | | | | |")
            continue
        f = r["final"]
        reading = r.get("numeric_method", "climb")
        gradient = r["gradient"] if reading == "climb" else f"{r['gradient']} ({reading})"
        lines.append(
            f"| {r['measure']} | {gradient} | {r['initial'][r['measure']]:.5f} | "
            f"{f[r['measure']]:.5f} | {f['eta0']:.4f} | {f['alpha_x']:.4f} | "
            f"{f['alpha_z']:.4f} | {f['beta_z']:.4f} | {r['iterations']} "
            f"({r['stopped_because']}) | {1e3 * r['tool_displacement_m']:.4f} |"
        )
    lines.append("")
    for key in data["optimize"]:
        lines += [f"![{key}](optimize_{key}/posture.png)", ""]
    return lines


def _report_starts_and_config(config: Config, data: dict) -> list[str]:
    s = data["starts"]
    return [
        "## The random starts",
        "",
        f"{s['count']} start postures from Drake IK (the tool on the curve's start, z_T within "
        f"10 deg of the normal; seed {s['seed']}), {s['duration_s']:g} s each.",
        "",
        starts_table({**s, "starts": []}),
        "![starts](starts/starts.png)",
        "",
        "## Configuration",
        "",
        "```yaml",
        dump_config(config).rstrip(),
        "```",
        "",
    ]


def _study_duration(st: dict) -> str:
    """The sentence on the conditions' duration and the run's size, where they differ."""
    text = ""
    d = st.get("condition_duration_s")
    if d is not None and d < st["starts_duration_s"]:
        text += (
            f" The conditions study's runs, its base among them, last {d:g} s (a shorter "
            "curve: like is compared with like)."
        )
    if st.get("estimate"):
        text += " " + st["estimate"]
    return text


def _judged_again(data: dict) -> str:
    """The sentence of a report judged again (``--report-only``) by other code than the
    runs', else nothing."""
    judged = data.get("judged")
    if not judged or judged.get("commit") == data["provenance"].get("commit"):
        return ""
    missing = _missing_later_runs(data)
    return (
        f" The verdicts were judged again from those runs (`redres reproduce --report-only`, "
        f"nothing rerun) at commit {judged['commit'][:10]}"
        f"{' (dirty tree)' if judged.get('dirty') else ''} on {judged['date']}: the rule "
        "below is that commit's"
        + (f"; not in these runs: {', '.join(missing)}." if missing else ".")
    )


def _missing_later_runs(data: dict) -> list[str]:
    """What a reproduction of this code runs that the runs of ``data`` lack (an older
    run judged again): where J is taken, the precise solver, Fig. 4's other readings."""
    d = data["data"]
    conditions = d["conditions"]
    climbs = d["climbs"].get("base") or [{}]
    readings = [climb_key(*c) for c in CLIMBS]
    missing = []
    if not any(name.startswith("measure_point=") for name in conditions):
        missing.append("the conditions of where J is taken (measure_point)")
    if "solver=precise" not in conditions:
        missing.append("the precise solver's condition (solver=precise)")
    if any(key not in climbs[0] for key in readings):
        missing.append("Fig. 4's other readings of the fixed step (the numeric climbs)")
    return missing
