"""The pages of ``redres bench``'s figures: bench.md and docs/benchmarks.md (every table,
every number from bench.json), bench_bus.md, and the bus's sentence in
docs/howto/real_arm.md."""

from __future__ import annotations

import json
from pathlib import Path

from redres.experiments.bench.bus import bus_sentence, bus_table
from redres.experiments.bench.collision import collision_table, collision_target_rows
from redres.experiments.bench.peers import peers_table
from redres.experiments.bench.pose import pose_table
from redres.experiments.bench.precision import precision_table
from redres.experiments.pages import between_markers

__all__ = [
    "BUS_SENTENCE_MARKERS",
    "bench_table",
    "benchmarks_markdown",
    "benchmarks_page",
    "bus_markdown",
    "bus_sentence_page",
]


def bus_markdown(data: dict) -> str:
    """bench_bus.md: the table of a ``redres bench --only bus`` JSON."""
    return "# The bus\n\n" + bus_table(data["bus"], data["provenance"])


def _row(name: str, st: dict) -> str:
    return f"| {name} | {st['median']:.1f} | {st['p10']:.1f} | {st['p90']:.1f} |"


def bench_table(data: dict) -> str:
    """bench.md: every figure of bench.json as tables."""
    lines = _provenance_lines(data)
    lines += _per_call_rows(data)
    lines += _tick_pieces_rows(data)
    lines += _ratio_bullets(data)
    lines += _osqp_rows(data)
    lines += _simulation_rows(data)
    if "collision" in data:
        lines += collision_table(data["collision"])
    return "\n".join(lines) + "\n"


def _provenance_lines(data: dict) -> list[str]:
    p = data["provenance"]
    v = p["versions"]
    return [
        f"Measured {p['date']} at commit {p['commit'][:10]}{' (dirty)' if p['dirty'] else ''} "
        f"on {p['machine']['cpu_count']} cores "
        f"({p['machine'].get('cpu_model') or p['machine']['processor']}), Python "
        f"{v['python']}, Drake {v['drake']}, numpy {v['numpy']}, numba {v['numba']}; "
        f"{data['configurations']} PR2 configurations x {data['rounds']} interleaved rounds"
        + (" (--quick)" if data["quick"] else "")
        + ".",
        "",
    ]


def _per_call_rows(data: dict) -> list[str]:
    lines = ["| per call [us] | median | p10 | p90 |", "|---|---|---|---|"]
    for k, val in data["jacobian_derivative_us"].items():
        lines.append(_row(f"dJ/dq: {k}", val))
    for k, val in data["measures_us"].items():
        lines.append(_row(f"measures: {k}", val))
    lines += [
        _row("controller tick, closed-loop configurations", data["controller_tick_us"]),
        _row("Drake DoDifferentialInverseKinematics, same configurations", data["diffik_tick_us"]),
        _row("controller tick, random configurations", data["controller_tick_random_us"]),
        _row("Drake DoDifferentialInverseKinematics, same", data["diffik_tick_random_us"]),
        _row("closed-loop kinematic simulation, per control tick", data["simulation_tick_us"]),
    ]
    return lines


#: The pieces of a closed-loop tick that bench.json times alone.
_PIECES = {
    "the evaluator's task state (kinematics, measures, gradients; compiled)": "task_state",
    "the measures vector it logs": "measures_vector",
    "the QP: pieces' rows, coefficient updates, OSQP through Drake, status": "qp",
    "the Lissajous reference": "reference",
}


def _tick_pieces_rows(data: dict) -> list[str]:
    pieces = data["pieces_us"]
    tick = data["simulation_tick_us"]["median"]
    rest = tick - sum(pieces[k]["median"] for k in _PIECES.values())
    lines = [
        "",
        "Where the time of a closed-loop tick goes (medians of each piece alone, same run;"
        " the rest is the simulation tick minus the pieces: Drake's simulator, the loggers,"
        " the calls between C++ and the Python systems):",
        "",
        "| piece | per tick [us] | share |",
        "|---|---|---|",
    ]
    for what, key in _PIECES.items():
        median = pieces[key]["median"]
        lines.append(f"| {what} | {median:.1f} | {100 * median / tick:.0f} % |")
    lines.append(f"| the rest | {rest:.1f} | {100 * rest / tick:.0f} % |")
    lines.append(f"| **closed-loop simulation tick** | **{tick:.1f}** | 100 % |")
    return lines


def _ratio_bullets(data: dict) -> list[str]:
    ws = data["warm_start"]
    lines = [
        "",
        f"* controller tick / DiffIK: **{data['ratio_tick_vs_diffik']:.2f}x** on consecutive "
        f"ticks of the closed loop, {data['ratio_tick_vs_diffik_random']:.2f}x on random "
        "configurations (a tick: the evaluator's task state -- kinematics, measures, "
        "gradients -- and the QP's update, OSQP and the command)",
        f"* simulation tick / DiffIK: **{data['ratio_simulation_tick_vs_diffik']:.2f}x**",
        f"* analytic dJ/dq vs AutoDiffXd: **{data['speedup_analytic_vs_autodiff']:.1f}x** "
        "faster; vs central differences "
        f"{data['speedup_analytic_vs_central_difference']:.1f}x; max |analytic - autodiff| = "
        f"{data['analytic_vs_autodiff_max_abs_error']:.1e}",
        "* OSQP warm start (closed loop, "
        f"{ws['scaling_1_from_zero']['ticks']} ticks, termination checked every iteration): "
        + "; ".join(
            f"scaling {sc}: {ws[f'scaling_{sc}_from_previous_solution']['mean_iterations']:.1f}"
            f" iterations per tick from the previous solution, "
            f"{ws[f'scaling_{sc}_from_zero']['mean_iterations']:.1f} from zero"
            for sc in (1, 10)
        ),
    ]
    if "startup" in data:
        st = data["startup"]
        lines.append(
            f"* start-up of `redres trace` (fresh processes, median of {st['rounds']}): "
            f"importing the command line {st['cli_import_s']:.2f} s, the command to the end "
            f"of its first chunk of ticks {st['trace_to_first_chunk_s']:.2f} s, a 0.2 s "
            f"run's whole command {st['trace_0_2_s_command_s']:.2f} s"
        )
    return lines


def _osqp_rows(data: dict) -> list[str]:
    lines = [
        "",
        "OSQP settings along consecutive closed-loop ticks (warm-started), the command "
        "against a QP solved to 1e-10:",
        "",
        "| OSQP eps | polishing | scaling | check every | tick median [us] | mean iterations "
        "| max command deviation [rad/s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for o in data["osqp_settings"]:
        lines.append(
            f"| {o['eps_abs']:g} | {o['polishing']} | {o['scaling']} | "
            f"{o.get('check_termination', 25)} | "
            f"{o['controller_tick_us']['median']:.1f} | {o['mean_iterations']:.1f} | "
            f"{o['max_command_deviation_rad_s']:.1e} |"
        )
    return lines


def _simulation_rows(data: dict) -> list[str]:
    sim = data["simulation"]
    lines = ["", "| simulation | figure |", "|---|---|"]
    for mode in ("kinematic", "dynamic"):
        r = sim[f"real_time_factor_{mode}"]
        lines.append(
            f"| real-time factor, {mode} ({r['simulated_s']:g} s trace) | "
            f"{r['real_time_factor']:.1f}x |"
        )
    if "full_length_run" in sim:
        f = sim["full_length_run"]
        lines += [
            f"| full-length run ({f['simulated_s']:g} s, recorded): wall of the command [s] "
            f"| {f['wall_s']:.1f} |",
            f"| full-length run: real-time factor of the simulation "
            f"| {f['real_time_factor']:.1f}x |",
            f"| full-length run: peak resident memory [MB] | {f['peak_rss_mb']:.0f} |",
            f"| full-length run: recording.html [MB] | {f['recording_html_mb']:.1f} |",
        ]
    if "full_comparison" in sim:
        c = sim["full_comparison"]
        lines.append(
            f"| full comparison, 3 methods x {c['simulated_s_each']:g} s, {c['jobs']} jobs: "
            f"wall [s] | {c['wall_s']:.1f} |"
        )
    return lines


def benchmarks_markdown(data: dict, bus: dict | None = None, by_hand: dict | None = None) -> str:
    """docs/benchmarks.md: what is measured and how, the targets against their figures,
    then every table of bench.md -- every number from ``data`` (bench.json); the bus
    section from ``bus`` (a ``redres bench --only bus`` JSON, bench_bus.json) when
    given, else from ``data``'s own when it has one; ``by_hand`` (bench_by_hand.json):
    what was measured by hand beside them, which this command does not rerun."""
    lines = _intro_lines(bus is not None) + _target_rows(data)
    lines += [
        "",
        'Where the controller tick\'s time goes: the table "where the time goes" below. The '
        "QP piece is pybind calls into Drake (the pieces' rows written into the stacked "
        "constraint, its and the cost's `UpdateCoefficients`, `OsqpSolver.Solve`, reading "
        "the result) and OSQP itself, which Drake's `OsqpSolver` sets up anew on every call "
        "(a new workspace: scaling, factorisation); DiffIK does the same work in C++ without "
        "the Python calls between the pieces.",
        "",
        *([by_hand["text"], ""] if by_hand else []),
        "## Results",
        "",
        bench_table(data),
    ]
    if "peers" in data:
        lines += [
            "",
            "## Peers, each call as its users pay it (experiments/bench/peers.py)",
            "",
            peers_table(data["peers"]),
        ]
    if "pose" in data:
        lines += [
            "",
            "## The pose task beside Drake's DifferentialInverseKinematicsSystem "
            "(experiments/bench/pose.py)",
            "",
            pose_table(data["pose"]),
        ]
    if "precision" in data:
        lines += [
            "",
            "## Precision with and without active rows (experiments/bench/precision.py)",
            "",
            precision_table(data["precision"]),
        ]
    if bus is not None:
        section, measured = bus["bus"], bus["provenance"]
    else:
        section, measured = data.get("bus"), None
    if section is not None:
        lines += ["", "## The bus", "", bus_table(section, measured)]
    return "\n".join(lines)


def _intro_lines(bus_apart: bool) -> list[str]:
    """What the page measures and how, and how to rerun it (``bus_apart``: the bus
    section measured on its own, from bench_bus.json)."""
    return [
        "# Benchmarks",
        "",
        "How fast redres is, measured by `redres bench` against baselines measured **in the "
        "same process and run**: Drake's own C++ `DoDifferentialInverseKinematics` for the "
        "controller tick and the closed-loop simulation, Drake's `AutoDiffXd` plant (and "
        "central differences) for dJ/dq. The machines here are shared and noisy, so every "
        "timing is the per-call time over a batch of the same PR2 configurations, the "
        "batches of all benchmarks interleaved over rounds, reported as {median, p10, p90}; "
        "the ratios are ratios of medians from one run. This page is generated from "
        "[bench.json](bench.json) (`benchmarks_markdown` in `experiments/bench/tables.py`)"
        + (
            ", the bus section from [bench_bus.json](bench_bus.json), measured on its own"
            if bus_apart
            else ""
        )
        + ".",
        "",
        "Rerun: `.venv/bin/redres bench --out results/bench` (`--quick`: fewer rounds, no "
        "full-length runs)"
        + (
            "; the bus alone: `.venv/bin/redres bench --only bus` (bench_bus.json; the page "
            "again: `python -m redres.experiments.bench --write` with both JSON files in "
            "docs/)"
            if bus_apart
            else ""
        )
        + ".",
        "",
    ]


def _target_rows(data: dict) -> list[str]:
    """The targets against their figures."""
    sim = data["simulation"]
    lines = [
        "## Against the targets",
        "",
        "| target | measured |",
        "| --- | --- |",
        f"| controller tick at most 1.0x Drake's DiffIK (at least 1.1x) | "
        f"{data['ratio_tick_vs_diffik']:.2f}x on consecutive closed-loop ticks "
        f"({data['controller_tick_us']['median']:.1f} us against "
        f"{data['diffik_tick_us']['median']:.1f} us); {data['ratio_tick_vs_diffik_random']:.2f}x "
        f"on random configurations ({data['controller_tick_random_us']['median']:.1f} us against "
        f"{data['diffik_tick_random_us']['median']:.1f} us) |",
        f"| closed-loop simulation tick at most 1.3x DiffIK (at least 1.6x) | "
        f"{data['ratio_simulation_tick_vs_diffik']:.2f}x "
        f"({data['simulation_tick_us']['median']:.1f} us per control tick) |",
        f"| analytic dJ/dq against the AutoDiffXd Jacobian | "
        f"{data['speedup_analytic_vs_autodiff']:.1f}x faster |",
    ]
    if "full_length_run" in sim:
        f = sim["full_length_run"]
        lines.append(
            f"| a full-length kinematic run at least 35x real time | "
            f"{f['real_time_factor']:.1f}x (recorded; the simulation's own wall time "
            f"{f['simulate_wall_s']:.1f} s, the whole command {f['wall_s']:.1f} s) |"
        )
    if "full_comparison" in sim:
        c = sim["full_comparison"]
        lines.append(
            f"| the full 3-method comparison (3 x {c['simulated_s_each']:g} s, 2 workers) in at "
            f"most 40 s | {c['wall_s']:.1f} s (the whole `redres compare` command, Dask cluster "
            "included) |"
        )
    if "startup" in data:
        st = data["startup"]
        lines.append(
            f"| start-up of `redres trace`, measured (fresh processes, median of {st['rounds']}) "
            f"| the command to its first chunk of ticks {st['trace_to_first_chunk_s']:.2f} s, of "
            f"which importing the command line {st['cli_import_s']:.2f} s |"
        )
    if "collision" in data:
        lines += collision_target_rows(data["collision"])
    return lines


def benchmarks_page(docs: Path) -> str:
    """docs/benchmarks.md from the JSON committed in ``docs``: bench.json, and
    bench_bus.json and bench_by_hand.json when they are there."""

    def optional(name: str) -> dict | None:
        path = docs / name
        return json.loads(path.read_text()) if path.is_file() else None

    data = json.loads((docs / "bench.json").read_text())
    return benchmarks_markdown(data, optional("bench_bus.json"), optional("bench_by_hand.json"))


#: The lines of docs/howto/real_arm.md between which the bus's measured sentence sits.
BUS_SENTENCE_MARKERS = ("<!-- bus-latency -->", "<!-- /bus-latency -->")


def bus_sentence_page(docs: Path) -> str:
    """docs/howto/real_arm.md with the sentence of the bus's measured figures
    (``bus.bus_sentence`` of bench_bus.json, or of bench.json's section) between
    ``BUS_SENTENCE_MARKERS`` (ValueError without them, once each)."""
    bus_path = docs / "bench_bus.json"
    data = json.loads((bus_path if bus_path.is_file() else docs / "bench.json").read_text())
    page = docs / "howto" / "real_arm.md"
    sentence = bus_sentence(data, "../benchmarks.md#the-bus")
    return between_markers(page.read_text(), page, BUS_SENTENCE_MARKERS, sentence)
