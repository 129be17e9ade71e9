"""The ``redres`` command line.

Exit status: 0 success; 1 a run or a tool failed (a job of ``compare``, Graphviz's
``dot``); 2 bad input (configuration, model, arguments, output directory; an output that
cannot be written, e.g. no space left) with a one-line message and no traceback
(``--debug`` shows one); 128 + the signal's number when a stop signal stopped it -- 130
Ctrl-C (SIGINT), 143 SIGTERM, 129 SIGHUP, the shell's convention -- with what was
simulated written (``summary.json`` says ``"complete": false``; a run that had finished
stays ``"complete": true``, the pictures not drawn listed missing).
"""

from __future__ import annotations

import argparse
import copy
import gc
import signal
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from redres.experiments.errors import EngineError, MeshcatError, OutputError, UsageError
from redres.experiments.live import DEFAULT_HOST

if TYPE_CHECKING:
    from redres.diagrams.config import Config
    from redres.diagrams.scenario import Scenario
    from redres.diagrams.summary import RunSummary
    from redres.experiments.engine import Engine

# Each command imports what it runs when it runs (Drake, Numba's kernels, matplotlib,
# Dask, scipy, the diagram builders): `redres --help` or a bad argument answers without
# them, and `redres trace` does not wait for the modules of the other commands.
EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
#: What a command returns when a stop signal stopped it; ``main`` exits with 128 + the
#: signal's number (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP).
EXIT_INTERRUPTED = 130


# ------------------------------------------------------------------ arguments
def _number(text: str) -> float:
    """``text`` as a float, or the ArgumentTypeError argparse reports."""
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None


def _positive_float(text: str) -> float:
    value = _number(text)
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number > 0")
    return value


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{text!r}: must be >= 1")
    return value


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r}: must be in [1, 65535]")
    return value


def _add_config_file_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--config",
        metavar="FILE",
        action="append",
        help="YAML merged over the defaults (repeat: each file merged over the ones before)",
    )


def _add_config_arguments(p: argparse.ArgumentParser) -> None:
    _add_config_file_argument(p)
    p.add_argument("--duration", type=_positive_float, metavar="S", help="simulated time [s]")
    p.add_argument("--mode", choices=["dynamic", "kinematic"], help="joint-level tracking")


def _load(args) -> Config:
    """The configuration with the command line's overrides, checked completely -- the
    fields, the path's file, and the arm model they name -- before anything is run or
    written; its start posture solved (``arm.initial_positions``), so that the jobs the
    command hands it to (a ``Config`` travels to the engine's workers; a ``Scenario``,
    holding Drake objects, does not) resolve their scenarios without solving it again."""
    return _load_scenario(args).config


def _load_scenario(args) -> Scenario:
    """:func:`_load`'s configuration resolved once (``diagrams.scenario``): the arm
    loaded and the start posture solved, kept for the run."""
    from redres.diagrams.config import config_source, load_config
    from redres.diagrams.scenario import resolve_scenario

    config = load_config(args.config)
    if getattr(args, "duration", None) is not None:
        config.simulation.duration = args.duration
    if getattr(args, "mode", None) is not None:
        config.simulation.mode = args.mode
    if getattr(args, "method", None) is not None:
        config.controller.method = args.method
    if getattr(args, "live", False):  # a live run goes at --realtime-rate (Drake's)
        config.simulation.simulator.target_realtime_rate = args.realtime_rate or 1.0
    # Validated once more there (the flags above may have changed it), its reference
    # resolved and the start posture solved (initial_positions: auto, start_eta0), so
    # that a posture that cannot be found is an error before anything is written.
    return resolve_scenario(config, config_source(args.config))


def _add_engine_arguments(p: argparse.ArgumentParser) -> None:
    group = p.add_mutually_exclusive_group()
    group.add_argument(
        "--workers",
        "--jobs",
        dest="workers",
        type=_positive_int,
        metavar="N",
        help="worker processes of the embedded Dask cluster on 127.0.0.1 (default: cores)",
    )
    group.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask cluster, e.g. tcp://10.0.0.5:8786 (redres installed "
        "on its workers)",
    )
    p.add_argument("--dashboard", action="store_true", help="serve Dask's dashboard (loopback)")


def _engine(args) -> Engine:
    """The engine of the command: an existing cluster is joined at once (an unreachable
    scheduler is an error before anything is written); a local one starts at the first
    run, after the outputs are checked."""
    from redres.experiments.engine import Engine

    engine = Engine(workers=args.workers, scheduler=args.scheduler, dashboard=args.dashboard)
    return engine.connect() if args.scheduler else engine


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="redres",
        description=(
            "Reactive task-oriented redundancy resolution on Drake: a QP velocity "
            "controller that makes a redundant arm trace a curve on a plate while it "
            "keeps clear of singularities, keeps its tool in an orientation cone and "
            "shapes its posture for velocity transmission along the task."
        ),
    )
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    _add_config_parser(sub)
    _add_diagram_parser(sub)
    _add_trace_parser(sub)
    _add_compare_parser(sub)
    _add_sweep_parser(sub)
    _add_optimize_parser(sub)
    _add_reproduce_parser(sub)
    _add_bench_parser(sub)
    _add_drive_parser(sub)
    _add_robot_sim_parser(sub)
    _add_plots_parser(sub)
    return parser


def _add_plots_parser(sub) -> None:
    """``redres plots`` and its arguments."""
    p = sub.add_parser(
        "plots",
        help="draw the pictures a run's results file lists as missing (after Ctrl-C, "
        "SIGTERM or a full disk), from the results in DIR and its folders",
    )
    p.add_argument(
        "dir", metavar="DIR", help="the output directory of a command (e.g. results/trace)"
    )
    p.add_argument("--force", action="store_true", help="draw every picture again")


def _add_config_parser(sub) -> None:
    """``redres config`` and its arguments."""
    p = sub.add_parser("config", help="print the full effective configuration as YAML")
    _add_config_file_argument(p)


def _add_diagram_parser(sub) -> None:
    """``redres diagram`` and its arguments."""
    p = sub.add_parser("diagram", help="the tracing diagram as a picture (Graphviz)")
    _add_config_file_argument(p)
    p.add_argument("--mode", choices=["dynamic", "kinematic"], help="joint-level tracking")
    p.add_argument("--out", metavar="DIR", default="results/diagram", help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")


def _add_trace_parser(sub) -> None:
    """``redres trace`` and its arguments."""
    p = sub.add_parser("trace", help="simulate one tracing run and write its outputs")
    _add_config_arguments(p)
    p.add_argument(
        "--method",
        type=_method,
        metavar="M",
        help="0, 1, 2 (paper, VI-B); peers: diffik, diffik_system (Drake's), pink",
    )
    p.add_argument("--out", metavar="DIR", default="results/trace", help="output directory")
    p.add_argument("--no-record", action="store_true", help="no Meshcat recording")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
    live = p.add_argument_group("live Meshcat (--live)")
    live.add_argument(
        "--live",
        action="store_true",
        help="show the run in Meshcat as it goes (prints the URL), at --realtime-rate; "
        "after the run, keep the server up until Ctrl-C",
    )
    live.add_argument(
        "--realtime-rate",
        type=_positive_float,
        metavar="R",
        help="with --live: run at R times real time (default 1.0)",
    )
    live.add_argument(
        "--port",
        type=_port,
        metavar="P",
        help="with --live: Meshcat's port (default: 7000, or the next free one)",
    )
    live.add_argument(
        "--host",
        metavar="ADDRESS",
        help=f"with --live: the address Meshcat listens on (default {DEFAULT_HOST}: this "
        "machine only; another address exposes the scene to the network)",
    )


def _add_compare_parser(sub) -> None:
    """``redres compare`` and its arguments."""
    p = sub.add_parser("compare", help="the methods on the same task, on a Dask cluster")
    _add_config_arguments(p)
    p.add_argument(
        "--methods",
        default="0,1,2",
        metavar="LIST",
        help="comma-separated methods among 0, 1, 2, diffik, diffik_system, pink (default 0,1,2)",
    )
    _add_engine_arguments(p)
    p.add_argument("--out", metavar="DIR", default="results/compare", help="output directory")
    p.add_argument(
        "--starts",
        type=_positive_int,
        metavar="K",
        help="run from K random IK start configurations instead",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    p.add_argument("--no-record", action="store_true", help="no Meshcat recordings")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")


def _add_sweep_parser(sub) -> None:
    """``redres sweep`` and its arguments."""
    p = sub.add_parser("sweep", help="runs over a grid of configuration keys, on a Dask cluster")
    _add_config_arguments(p)
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=V1,V2,...",
        help="a dotted configuration key and its values (repeat: the product of the grids)",
    )
    p.add_argument(
        "--random",
        action="append",
        default=[],
        metavar="KEY=LO:HI",
        help="a dotted key drawn uniformly in [LO, HI] (--samples draws per grid point)",
    )
    p.add_argument("--samples", type=_positive_int, default=1, metavar="N")
    p.add_argument("--seed", type=int, default=0, help="seed of the random draws")
    p.add_argument("--no-record", action="store_true", help="keep only each run's summary")
    _add_engine_arguments(p)
    p.add_argument("--out", metavar="DIR", default="results/sweep", help="output directory")
    p.add_argument("--resume", action="store_true", help="run only what --out lacks")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")


def _add_optimize_parser(sub) -> None:
    """``redres optimize`` and its arguments."""
    p = sub.add_parser("optimize", help="climb one measure with the tool held (Figs. 4-5)")
    _add_config_file_argument(p)
    p.add_argument("--measure", required=True, choices=["eta0", "alpha_x", "alpha_z", "beta_z"])
    p.add_argument("--gradient", default="analytic", choices=["analytic", "numeric"])
    p.add_argument(
        "--step",
        type=_positive_float,
        default=0.01,
        metavar="RAD",
        help="forward-difference step of --gradient numeric [rad] (0.01)",
    )
    p.add_argument(
        "--numeric-method",
        default="climb",
        choices=["climb", "fixed_step", "coordinate"],
        help="the reading of --gradient numeric: the climb with backtracking (default), "
        "steps of fixed length --step along the normalised forward-difference gradient, or "
        "the gradient-free search one joint at a time by +-STEP (the tool re-projected)",
    )
    p.add_argument("--max-iterations", type=_positive_int, default=50000, metavar="N")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output directory (default results/optimize_MEASURE_GRADIENT)",
    )
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")


def _add_reproduce_parser(sub) -> None:
    """``redres reproduce`` and its arguments."""
    p = sub.add_parser("reproduce", help="every experiment of the paper, and REPORT.md")
    _add_config_arguments(p)
    p.add_argument("--out", metavar="DIR", default="results/reproduce", help="output directory")
    _add_engine_arguments(p)
    p.add_argument(
        "--starts",
        type=_positive_int,
        metavar="K",
        help="random starts of the verdicts (default 12; with --full, 20)",
    )
    p.add_argument(
        "--starts-duration",
        type=_positive_float,
        metavar="S",
        help="simulated time of each start's run [s] (default 60; with --full, the whole curve)",
    )
    p.add_argument(
        "--full",
        action="store_true",
        help="whole-curve runs from the starts, more climbs and a finer conditions grid",
    )
    p.add_argument(
        "--conditions",
        action="store_true",
        help="also the conditions study (--full runs it with a finer grid)",
    )
    p.add_argument(
        "--report-only",
        action="store_true",
        help="rebuild REPORT.md from the reproduce.json already in --out (runs nothing)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    p.add_argument("--no-record", action="store_true", help="no Meshcat recordings")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")


def _add_bench_parser(sub) -> None:
    """``redres bench`` and its arguments."""
    p = sub.add_parser("bench", help="benchmarks against Drake's DiffIK and AutoDiffXd")
    p.add_argument("--quick", action="store_true", help="about half a minute")
    p.add_argument(
        "--only",
        choices=["bus"],
        help="one section alone: bus, drive against robot-sim over memq and UDP at 200 Hz "
        "and 1 kHz (bench_bus.json, bench_bus.md)",
    )
    p.add_argument(
        "--out",
        metavar="DIR",
        help="output directory (results/bench; with --only bus results/bench_bus)",
    )
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")


def _fraction(text: str) -> float:
    value = _number(text)
    if not 0.0 <= value < 1.0:
        raise argparse.ArgumentTypeError(f"{text!r}: must be in [0, 1)")
    return value


def _nonnegative_float(text: str) -> float:
    value = _number(text)
    if not 0.0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number >= 0")
    return value


def _add_drive_parser(sub) -> None:
    """``redres drive`` and its arguments."""
    p = sub.add_parser("drive", help="drive a robot on the LCM bus (hardware: section)")
    _add_config_file_argument(p)
    p.add_argument("--duration", type=_positive_float, metavar="S", help="run time [s]")
    p.add_argument("--out", metavar="DIR", default="results/drive", help="output directory")
    p.add_argument("--no-record", action="store_true", help="no Meshcat recording")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")


def _add_robot_sim_parser(sub) -> None:
    """``redres robot-sim`` and its arguments."""
    p = sub.add_parser(
        "robot-sim", help="a simulated Panda on the LCM bus (the driver's stand-in), until Ctrl-C"
    )
    _add_config_file_argument(p)
    p.add_argument(
        "--drop-status",
        type=_fraction,
        default=0.0,
        metavar="FRACTION",
        help="leave out this fraction of the status messages, at random",
    )
    p.add_argument(
        "--status-delay-ms",
        type=_nonnegative_float,
        default=0.0,
        metavar="MS",
        help="publish each status this late [ms]",
    )
    p.add_argument("--duration", type=_positive_float, metavar="S", help="stop after S seconds [s]")


def _cmd_drive(args) -> int:
    from redres.diagrams.config import config_source, load_config
    from redres.experiments.drive import run_drive
    from redres.experiments.outputs import prepare_output_directory

    config = load_config(args.config)
    if args.duration is not None:
        config.simulation.duration = args.duration
    # Validated when loaded (--duration is a positive number); again, with the robot's
    # posture, where the scenario is resolved (diagrams.bus_run.drive_scenario).
    out = prepare_output_directory(args.out, args.force)
    return run_drive(config, out, not args.no_record, config_source(args.config), _summary_table)


def _cmd_robot_sim(args) -> int:
    from redres.experiments.robot_sim import print_counts, run_robot_sim

    scenario = _load_scenario(argparse.Namespace(config=args.config))
    hw = scenario.config.hardware
    print(
        f"redres robot-sim: the Panda on {hw.lcm_url}: status on {hw.status_channel} at "
        f"{hw.status_rate_hz:g} Hz, velocity commands on {hw.command_channel} "
        f"(expire after {hw.expire_s:g} s); Ctrl-C stops",
        file=sys.stderr,
        flush=True,
    )
    counts = run_robot_sim(scenario, args.drop_status, args.status_delay_ms * 1e-3, args.duration)
    print_counts(counts)
    return EXIT_OK if args.duration is not None else EXIT_INTERRUPTED


def _method(text: str):
    from redres.systems.peers import METHODS

    if text in ("0", "1", "2"):
        return int(text)
    if text in METHODS:  # the peers: diffik, diffik_system, pink
        return text
    raise argparse.ArgumentTypeError(f"{text!r}: must be one of {', '.join(map(str, METHODS))}")


# ------------------------------------------------------------------- commands
def _cmd_config(args) -> int:
    from redres.diagrams.config import dump_config_in_full, load_config

    config = load_config(args.config)
    sys.stdout.write(dump_config_in_full(config))
    return EXIT_OK


def _summary_table(s: RunSummary) -> str:
    def mm(x):
        return "n/a" if x is None else f"{1e3 * x:.4f}"

    def num(x, digits=4):
        return "n/a" if x is None else f"{x:.{digits}f}"

    e, es = s.tracking_error_m, s.tracking_error_after_settle_m
    rows = [
        ("method", s.method),
        ("mode", s.mode),
        ("simulated [s]", f"{s.duration_s:.1f}" + ("" if s.complete else " (interrupted)")),
        ("ticks", s.ticks),
        ("|eta1| max / rms [mm]", f"{mm(e.max)} / {mm(e.rms)}"),
        (f"|eta1| after {s.settle_time_s:g} s max / rms [mm]", f"{mm(es.max)} / {mm(es.rms)}"),
        ("eta0 min (b0)", f"{num(s.eta0.min)} ({s.eta0.bound:g})"),
        ("eta2 min (b2)", f"{num(s.eta2.min)} ({s.eta2.bound:.4f})"),
        ("alpha_x mean [m/rad]", num(s.alpha_x.mean)),
        ("beta_z mean", num(s.beta_z.mean)),
        ("cos(phi) mean", num(s.cos_phi.mean)),
        ("solver failures / fallback ticks", f"{s.solver.failures} / {s.solver.fallback_ticks}"),
        (
            "wall time [s] (real-time factor)",
            f"{s.wall_time_s:.1f} ({s.real_time_factor or 0:.2f}x)",
        ),
    ]
    if s.collision is not None:
        c = s.collision
        d = c["min_distance_m"]
        pair = ", ".join(c["min_pair"]) if c["min_pair"] else "none within reach"
        safety = s.config.get("controller", {}).get("collision", {}).get("safety_distance")
        rows[-1:-1] = [
            (
                "collision min [mm] (safety), pair",
                f"{'-' if d is None else format(1e3 * d, '.1f')} ({1e3 * safety:g}), {pair}",
            ),
            (
                "collision rows max / ticks below safety",
                f"{c['active_rows_max']} / {c['below_safety_ticks']}",
            ),
        ]
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += [f"warning: {w}" for w in s.warnings]
    return "\n".join(lines)


def _cmd_diagram(args) -> int:
    from redres.experiments.diagram_picture import (
        GraphvizError,
        install_hint,
        write_diagram_picture,
    )
    from redres.experiments.outputs import prepare_output_directory

    scenario = _load_scenario(args)
    out = prepare_output_directory(args.out, args.force)
    try:
        picture = write_diagram_picture(scenario, out)
    except GraphvizError as e:
        print(f"redres diagram: error: {e} ({out / 'diagram.dot'} is written)", file=sys.stderr)
        return EXIT_FAILURE
    for path in (picture.dot, *picture.pictures):
        print(path)
    if not picture.pictures:
        print(f"redres diagram: {install_hint(picture.dot)}", file=sys.stderr)
    return EXIT_OK


def _check_live_arguments(args) -> None:
    if args.live:
        if args.no_record:
            raise UsageError("--no-record: not with --live (a live run is recorded too)")
        return
    for flag, value in (
        ("--realtime-rate", args.realtime_rate),
        ("--port", args.port),
        ("--host", args.host),
    ):
        if value is not None:
            raise UsageError(f"{flag}: only with --live")


def _cmd_trace(args) -> int:
    from redres.experiments.live import (
        exposure_warning,
        start_live_meshcat,
        wait_until_interrupted,
    )
    from redres.experiments.outputs import prepare_output_directory
    from redres.experiments.progress import TraceProgress
    from redres.experiments.trace_job import run_trace, scenario_output_bytes

    _check_live_arguments(args)
    scenario = _load_scenario(args)
    config = scenario.config
    meshcat = None
    if args.live:
        host = DEFAULT_HOST if args.host is None else args.host
        meshcat = start_live_meshcat(host, args.port)
        warning = exposure_warning(host, meshcat.port())
        if warning:
            print(f"redres trace: {warning}", file=sys.stderr, flush=True)
    record = not args.no_record
    needed = scenario_output_bytes(scenario, record)
    out = prepare_output_directory(args.out, args.force, needed, "this run's outputs")
    if meshcat is not None:
        rate = config.simulation.simulator.target_realtime_rate
        print(f"Meshcat: {meshcat.web_url()}", flush=True)
        print(f"redres trace: live at {rate:g}x real time; Ctrl-C stops", file=sys.stderr)
    with TraceProgress("trace") as progress:
        run = run_trace(scenario, out, record, progress, meshcat, live=args.live)
    print(_summary_table(run.summary))
    print(f"outputs in {out}/", flush=True)
    if not run.complete or _stopped():
        return EXIT_INTERRUPTED
    if meshcat is not None:
        wait_until_interrupted(
            f"redres trace: the run is over; Meshcat stays up at {meshcat.web_url()} until Ctrl-C"
        )
    return EXIT_OK


def _cmd_compare(args) -> int:
    from redres.experiments.compare import (
        comparison_table,
        parse_methods,
        run_compare,
        run_starts,
        starts_table,
    )

    config = _load(args)
    try:
        methods = parse_methods(args.methods)
    except ValueError as e:
        raise UsageError(str(e)) from None
    with _engine(args) as engine:
        if args.starts:
            data = run_starts(
                config, args.out, engine, args.starts, args.seed, methods, force=args.force
            )
            print(starts_table(data))
            print(f"outputs in {args.out}/")
            return _status(data["complete"])
        result = run_compare(
            config, args.out, engine, methods, record=not args.no_record, force=args.force
        )
    print(comparison_table(result.summaries, result.errors, result.complete))
    print(f"outputs in {result.out}/")
    if result.errors:
        return 1
    return _status(result.complete)


def _cmd_sweep(args) -> int:
    from redres.experiments.sweep import SweepSpec, parse_grid, parse_random, plan, run_sweep

    config = _load(args)
    spec = SweepSpec(
        grid=dict(parse_grid(g) for g in args.grid),
        random=dict(parse_random(r) for r in args.random),
        samples=args.samples,
        seed=args.seed,
    )
    points = plan(config, spec)  # every run checked before the engine starts
    with _engine(args) as engine:
        result = run_sweep(
            config,
            spec,
            args.out,
            engine,
            record=not args.no_record,
            resume=args.resume,
            force=args.force,
            points=points,
        )
    done = sum(1 for r in result.data["runs"] if r["status"] == "done")
    print(f"{done} of {len(result.data['runs'])} runs done, {result.failed} failed")
    print(f"outputs in {result.out}/")
    if not result.complete or _stopped():
        return EXIT_INTERRUPTED
    return 1 if result.failed else EXIT_OK


def _cmd_optimize(args) -> int:
    from redres.experiments.optimize import run_optimize
    from redres.experiments.outputs import prepare_output_directory
    from redres.experiments.progress import ClimbProgress

    config = _load(args)
    out = args.out or f"results/optimize_{args.measure}_{args.gradient}"
    out = prepare_output_directory(out, args.force)
    with ClimbProgress(args.measure) as progress:
        r = run_optimize(
            config,
            args.measure,
            args.gradient,
            args.step,
            out,
            args.numeric_method,
            progress=progress,
            max_iterations=args.max_iterations,
        )
    print(
        f"max {r.measure} with the {r.gradient} gradient: {r.initial[r.measure]:.6g} -> "
        f"{r.final[r.measure]:.6g} in {r.iterations} steps ({r.stopped_because}); "
        f"tool held within {1e3 * r.tool_displacement_m:.4f} mm"
    )
    print("final: " + ", ".join(f"{k} = {v:.4f}" for k, v in r.final.items()))
    print(f"outputs in {out}/")
    return _status(r.complete)


def _print_claims(data: dict, out) -> None:
    for c in data["claims"]:
        print(f"{c['figure']:8s} {c['verdict']:15s} {c['claim']}")
    print(f"report: {out}/REPORT.md")


def _cmd_reproduce(args) -> int:
    from redres.experiments.reproduce.run import rebuild_report, run_reproduce
    from redres.experiments.reproduce.settings import DEFAULT, FULL

    config = _load(args)
    if args.report_only:
        if not (Path(args.out) / "reproduce.json").is_file():
            raise UsageError(f"--out {args.out}: no reproduce.json from an earlier run there")
        _print_claims(rebuild_report(config, Path(args.out)), args.out)
        return EXIT_OK
    settings = copy.deepcopy(FULL if args.full else DEFAULT)
    if args.starts is not None:
        settings.starts = args.starts
        settings.climb_starts = min(settings.climb_starts, args.starts)
        settings.condition_starts = min(settings.condition_starts, args.starts)
    if args.starts_duration is not None:
        settings.starts_duration = args.starts_duration
    settings.conditions = settings.conditions or args.conditions
    with _engine(args) as engine:
        data = run_reproduce(
            config,
            args.out,
            engine,
            settings,
            seed=args.seed,
            record=not args.no_record,
            force=args.force,
        )
    _print_claims(data, args.out)
    return _status(data["complete"])


def _cmd_bench(args) -> int:
    from redres.experiments.bench.run import run_bench, run_bus_bench
    from redres.experiments.bench.size import FULL, QUICK
    from redres.experiments.outputs import prepare_output_directory

    default = "results/bench_bus" if args.only == "bus" else "results/bench"
    out = prepare_output_directory(args.out or default, args.force)
    if args.only == "bus":
        data = run_bus_bench(out, args.quick)
        print((out / "bench_bus.md").read_text())
        print(f"outputs in {out}/ ({data['bench_wall_s']:.0f} s)")
        return EXIT_OK
    data = run_bench(out, QUICK if args.quick else FULL)
    if data["complete"]:
        print((out / "bench.md").read_text())
    print(f"outputs in {out}/ ({data['bench_wall_s']:.0f} s)")
    return _status(data["complete"])


def _cmd_plots(args) -> int:
    from redres.experiments.redraw import draw_missing_pictures

    drawn = draw_missing_pictures(Path(args.dir), force=args.force)
    for path in drawn.drawn:
        print(path)
    for line in drawn.notes:
        print(f"redres plots: {line}", file=sys.stderr)
    return EXIT_INTERRUPTED if drawn.stopped else EXIT_OK


def _stopped() -> bool:
    """Whether a stop signal came during the command (e.g. while its pictures were drawn,
    after its runs had finished)."""
    from redres.diagrams.interrupt import received_stop_signal

    return received_stop_signal() is not None


def _status(complete: bool) -> int:
    return EXIT_OK if complete and not _stopped() else EXIT_INTERRUPTED


COMMANDS = {
    "sweep": _cmd_sweep,
    "bench": _cmd_bench,
    "reproduce": _cmd_reproduce,
    "config": _cmd_config,
    "diagram": _cmd_diagram,
    "trace": _cmd_trace,
    "compare": _cmd_compare,
    "optimize": _cmd_optimize,
    "drive": _cmd_drive,
    "robot-sim": _cmd_robot_sim,
    "plots": _cmd_plots,
}


def main(argv: list[str] | None = None) -> int:
    from redres.diagrams.interrupt import STOP_SIGNALS, stop_signals_as_interrupt

    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK
    # SIGTERM and SIGHUP stop a command as Ctrl-C does (and Ctrl-C raises
    # KeyboardInterrupt even when started with SIGINT ignored, e.g. `cmd &`).
    try:
        with stop_signals_as_interrupt(restore=argv is not None):
            code = _run_command(args)
            if argv is None:
                # The process ends now, its outputs written: a signal during its exit
                # handlers would only print a traceback.
                for s in STOP_SIGNALS:
                    signal.signal(s, signal.SIG_IGN)
    except KeyboardInterrupt:  # the instant the command returned
        code = EXIT_INTERRUPTED
    if code == EXIT_INTERRUPTED:
        code = _interrupted_status()
    if argv is None and code > 128:
        _end_quickly()
    return code


def _run_command(args) -> int:
    from redres.diagrams.config import ConfigError

    try:
        return COMMANDS[args.command](args)
    except (ConfigError, UsageError, OutputError, EngineError, MeshcatError) as e:
        if args.debug:
            raise
        print(f"redres {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"redres {args.command}: interrupted ({_signal_name()})", file=sys.stderr)
        return EXIT_INTERRUPTED


def _signal_name() -> str:
    from redres.diagrams.interrupt import received_stop_signal

    return signal.Signals(received_stop_signal() or signal.SIGINT).name


def _interrupted_status() -> int:
    """128 + the number of the stop signal that came first (Ctrl-C when none did: a
    command that ends interrupted without one, e.g. robot-sim at its end)."""
    from redres.diagrams.interrupt import received_stop_signal

    return 128 + (received_stop_signal() or signal.SIGINT)


def _end_quickly() -> None:
    """Before an interrupted command's process exits (everything written): the objects
    alive now are left out of the interpreter's last garbage collection, which would
    spend most of the second a stop signal is allowed on Drake's diagram, Meshcat,
    matplotlib and the modules, for memory the process gives back anyway. Exit handlers
    still run."""
    sys.stdout.flush()
    sys.stderr.flush()
    gc.freeze()


if __name__ == "__main__":
    sys.exit(main())
