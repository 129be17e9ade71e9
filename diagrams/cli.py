"""The ``redres`` command line.

Exit status: 0 success; 2 bad input (configuration, model, arguments, output directory)
with a one-line message and no traceback (``--debug`` shows one); 130 interrupted by
Ctrl-C (what was simulated is written, ``summary.json`` says ``"complete": false``).
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from redres.diagrams.arm import check_arm
from redres.diagrams.config import Config, ConfigError, dump_config, load_config, validate_config
from redres.diagrams.experiments.bench import run_bench
from redres.diagrams.experiments.compare import (
    comparison_table,
    default_jobs,
    run_compare,
    run_starts,
    starts_table,
)
from redres.diagrams.experiments.optimize import run_optimize
from redres.diagrams.experiments.outputs import OutputError, prepare_output_directory
from redres.diagrams.experiments.reproduce import rebuild_report, run_reproduce
from redres.diagrams.experiments.trace_job import ProgressBar, run_trace
from redres.diagrams.summary import RunSummary

EXIT_OK = 0
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class UsageError(ValueError):
    """Bad input that is not a configuration field (e.g. an output directory)."""


# ------------------------------------------------------------------ arguments
def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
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


def _add_config_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="YAML merged over the defaults")
    p.add_argument("--duration", type=_positive_float, metavar="S", help="simulated time [s]")
    p.add_argument("--mode", choices=["dynamic", "kinematic"], help="joint-level tracking")


def _load(args) -> Config:
    """The configuration with the command line's overrides, checked completely -- the
    fields, and the arm model they name -- before anything is run or written."""
    config = load_config(args.config)
    if getattr(args, "duration", None) is not None:
        config.simulation.duration = args.duration
    if getattr(args, "mode", None) is not None:
        config.simulation.mode = args.mode
    if getattr(args, "method", None) is not None:
        config.controller.method = args.method
    source = args.config or "default configuration"
    validate_config(config, source)

    try:
        # The start posture is solved here (initial_positions: auto, start_eta0), so
        # that a posture that cannot be found is an error before anything is written.
        return check_arm(config)
    except ConfigError as e:
        raise ConfigError(f"{source}: {e}") from None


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

    p = sub.add_parser("config", help="print the full effective configuration as YAML")
    p.add_argument("--config", metavar="FILE", help="YAML merged over the defaults")

    p = sub.add_parser("trace", help="simulate one tracing run and write its outputs")
    _add_config_arguments(p)
    p.add_argument("--method", type=int, choices=[0, 1, 2], help="0, 1 or 2 (paper, VI-B)")
    p.add_argument("--out", metavar="DIR", default="results/trace", help="output directory")
    p.add_argument("--no-record", action="store_true", help="no Meshcat recording")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
    p = sub.add_parser("compare", help="methods 0, 1 and 2 on the same task, in parallel")
    _add_config_arguments(p)
    p.add_argument("--jobs", type=_positive_int, metavar="N", help="processes (default: cores)")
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
    p = sub.add_parser("optimize", help="climb one measure with the tool held (Figs. 4-5)")
    p.add_argument("--config", metavar="FILE", help="YAML merged over the defaults")
    p.add_argument("--measure", required=True, choices=["eta0", "alpha_x", "alpha_z", "beta_z"])
    p.add_argument("--gradient", default="analytic", choices=["analytic", "numeric"])
    p.add_argument(
        "--step",
        type=_positive_float,
        default=0.01,
        metavar="RAD",
        help="forward-difference step of --gradient numeric [rad] (0.01)",
    )
    p.add_argument("--max-iterations", type=_positive_int, default=50000, metavar="N")
    p.add_argument(
        "--out",
        metavar="DIR",
        default=None,
        help="output directory (default results/optimize_MEASURE_GRADIENT)",
    )
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
    p = sub.add_parser("reproduce", help="every experiment of the paper, and REPORT.md")
    _add_config_arguments(p)
    p.add_argument("--out", metavar="DIR", default="results/reproduce", help="output directory")
    p.add_argument("--jobs", type=_positive_int, metavar="N", help="processes (default: cores)")
    p.add_argument(
        "--starts",
        type=int,
        default=20,
        metavar="K",
        help="random starts for the many-starts comparison (0: none; default 20)",
    )
    p.add_argument(
        "--starts-duration",
        type=_positive_float,
        default=None,
        metavar="S",
        help="simulated time of each start's run [s] (default 60; with --full, the whole curve)",
    )
    p.add_argument(
        "--full",
        action="store_true",
        help="run the random starts over the whole curve too (about 25 minutes)",
    )
    p.add_argument(
        "--report-only",
        action="store_true",
        help="rebuild REPORT.md from the outputs already in --out (runs nothing)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the random starts")
    p.add_argument("--no-record", action="store_true", help="no Meshcat recordings")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
    p = sub.add_parser("bench", help="benchmarks against Drake's DiffIK and AutoDiffXd")
    p.add_argument("--quick", action="store_true", help="about two minutes")
    p.add_argument("--out", metavar="DIR", default="results/bench", help="output directory")
    p.add_argument("--force", action="store_true", help="overwrite a non-empty --out")
    return parser


# ------------------------------------------------------------------- commands
def _cmd_config(args) -> int:
    config = load_config(args.config)
    sys.stdout.write(dump_config(config))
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
    width = max(len(k) for k, _ in rows)
    lines = [f"{k:<{width}}  {v}" for k, v in rows]
    lines += [f"warning: {w}" for w in s.warnings]
    return "\n".join(lines)


def _cmd_trace(args) -> int:
    config = _load(args)
    out = prepare_output_directory(args.out, args.force)
    run = run_trace(config, out, record=not args.no_record, progress=ProgressBar("trace"))
    print(_summary_table(run.summary))
    print(f"outputs in {out}/")
    return EXIT_OK if run.complete else EXIT_INTERRUPTED


def _cmd_compare(args) -> int:
    config = _load(args)
    jobs = args.jobs or default_jobs()
    if args.starts:
        data = run_starts(config, args.out, args.starts, args.seed, jobs, force=args.force)
        print(starts_table(data))
        print(f"outputs in {args.out}/")
        return EXIT_OK if data["complete"] else EXIT_INTERRUPTED
    result = run_compare(config, args.out, jobs, record=not args.no_record, force=args.force)
    print(comparison_table(result.summaries))
    print(f"outputs in {result.out}/")
    if any(s is None for s in result.summaries.values()):
        return 1
    return EXIT_OK if result.complete else EXIT_INTERRUPTED


def _cmd_optimize(args) -> int:
    config = _load(args)
    out = args.out or f"results/optimize_{args.measure}_{args.gradient}"
    out = prepare_output_directory(out, args.force)
    r = run_optimize(
        config, args.measure, args.gradient, args.step, out, max_iterations=args.max_iterations
    )
    print(
        f"max {r.measure} with the {r.gradient} gradient: {r.initial[r.measure]:.6g} -> "
        f"{r.final[r.measure]:.6g} in {r.iterations} steps ({r.stopped_because}); "
        f"tool held within {1e3 * r.tool_displacement_m:.4f} mm"
    )
    print("final: " + ", ".join(f"{k} = {v:.4f}" for k, v in r.final.items()))
    print(f"outputs in {out}/")
    return EXIT_OK


def _cmd_reproduce(args) -> int:
    config = _load(args)
    if args.report_only:
        if not (Path(args.out) / "reproduce.json").is_file():
            raise UsageError(f"--out {args.out}: no reproduce.json from an earlier run there")
        data = rebuild_report(config, Path(args.out))
        for c in data["claims"]:
            print(f"{c['figure']:8s} {c['verdict']:15s} {c['claim']}")
        print(f"report: {args.out}/REPORT.md")
        return EXIT_OK
    if args.starts < 0:
        raise UsageError(f"--starts {args.starts}: must be >= 0")
    starts_duration = args.starts_duration
    if starts_duration is None and not args.full:
        starts_duration = min(60.0, config.simulation.duration)
    data = run_reproduce(
        config,
        args.out,
        args.jobs or default_jobs(),
        starts=args.starts,
        starts_duration=starts_duration,
        seed=args.seed,
        record=not args.no_record,
        force=args.force,
    )
    for c in data["claims"]:
        print(f"{c['figure']:8s} {c['verdict']:15s} {c['claim']}")
    print(f"report: {args.out}/REPORT.md")
    return EXIT_OK if data["complete"] else EXIT_INTERRUPTED


def _cmd_bench(args) -> int:
    out = prepare_output_directory(args.out, args.force)
    data = run_bench(out, args.quick)
    print((out / "bench.md").read_text())
    print(f"outputs in {out}/ ({data['bench_wall_s']:.0f} s)")
    return EXIT_OK


COMMANDS = {
    "bench": _cmd_bench,
    "reproduce": _cmd_reproduce,
    "config": _cmd_config,
    "trace": _cmd_trace,
    "compare": _cmd_compare,
    "optimize": _cmd_optimize,
}


def main(argv: list[str] | None = None) -> int:
    # Ctrl-C raises KeyboardInterrupt even when started with SIGINT ignored (e.g. `cmd &`).
    signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return EXIT_OK

    try:
        return COMMANDS[args.command](args)
    except (ConfigError, UsageError, OutputError) as e:
        if args.debug:
            raise
        print(f"redres {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except KeyboardInterrupt:
        if args.debug:
            raise
        print(f"redres {args.command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
