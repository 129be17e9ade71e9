"""The peer table (docs/peers/peers.md, included by the site's how-to page),
written from committed JSON files: what each peer achieves on the task and what it costs.

    python -m redres.experiments.peers_table STARTS.json [STARTS.json ...]
        --bench PEERS_BENCH.json [--out docs/peers/peers.md] [--readme README.md]

* ``STARTS.json``: ``redres compare --methods 2,diffik,diffik_system,pink --starts K``'s
  starts.json (one arm each; ``--starts 1`` for a single start). Per arm and method, over
  the starts: tracking error rms [mm] (mean and worst), eta0 min (the lowest) against b0
  and the time below b0 [s] (mean), eta2 min (the lowest) against b2, alpha_x mean [m/rad]
  (mean), fallback and unsolved ticks (summed over the starts) and the run's wall time per
  control tick [us] (median over the starts: the whole diagram's, on the machine as it
  was, not a speed figure).
* ``PEERS_BENCH.json``: ``python -m redres.experiments.bench.peers``'s JSON (one arm) or
  ``--arms`` / ``redres bench``'s ``peers`` section (every arm, one run). Per arm and
  method, the speed figures of one run: each method's own call as its users pay it
  (``<name>.tick_us.{median, p90}``; ours: ``TaskQp.solve``), our wrapper around it
  (``<name>_tick``) and ``ratio_tick_vs_<name>`` (our tick / theirs, medians).

``--out`` gets the table with its sources (files, commits, dates); ``--readme`` gets the
table between the lines ``<!-- peers-table -->`` and ``<!-- /peers-table -->`` (the rest
of the file unchanged; the markers must be there).
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from pathlib import Path

from redres.experiments.bench.peers import arm_results
from redres.experiments.compare import label
from redres.experiments.outputs import atomic_write_text

__all__ = [
    "BEGIN",
    "END",
    "arm_label",
    "peers_markdown",
    "peers_rows",
    "replace_section",
]

BEGIN = "<!-- peers-table -->"
END = "<!-- /peers-table -->"

#: A compare method's name in the peers bench (its own call; ``<name>_tick`` our wrapper).
BENCH_NAMES = {"2": "ours", "diffik": "diffik", "diffik_system": "diffik_system", "pink": "pink"}

_ARM_LABELS = {
    "pr2_left_arm.urdf": "PR2 (ours)",
    "package://example-robot-data/robots/pr2_description/urdf/pr2.urdf": "official PR2",
    "package://example-robot-data/robots/panda_description/urdf/panda.urdf": "Panda",
    "package://example-robot-data/robots/xarm_description/urdf/xarm7.urdf": "xArm7",
}


def arm_label(model: str) -> str:
    """A short name of the arm's model (its file's stem when not a published arm)."""
    return _ARM_LABELS.get(model, Path(model).stem)


def _method(k: str):
    return int(k) if k.isdigit() else k


def _runs(data: dict, k: str) -> list[dict]:
    return [e["methods"][k] for e in data["starts"] if e["methods"].get(k) is not None]


def _values(runs: list[dict], name: str) -> list[float]:
    return [r[name] for r in runs if r.get(name) is not None]


def _bench_by_model(bench: dict | None) -> dict[str, dict]:
    """The peers bench's results keyed by the arm's model (``about.arm``)."""
    if bench is None:
        return {}
    return {data["about"]["arm"]: data for data in arm_results(bench).values()}


def peers_rows(starts: list[dict], bench: dict | None) -> list[dict]:
    """One row per arm and method: the figures of the table (None where not measured)."""
    by_model = _bench_by_model(bench)
    rows = []
    for data in starts:
        arm = data.get("arm", "?")
        speed = by_model.get(arm, {})
        for k in data["methods"]:
            runs = _runs(data, k)
            rms = _values(runs, "tracking_error_rms_mm")
            eta0 = _values(runs, "eta0_min")
            eta2 = _values(runs, "eta2_min")
            name = BENCH_NAMES.get(k)
            call = speed.get(name, {}).get("tick_us") if name else None
            wrapper = speed.get(f"{name}_tick", {}).get("tick_us") if name else None
            ratio = 1.0 if name == "ours" and call else speed.get(f"ratio_tick_vs_{name}")
            rows.append(
                {
                    "arm": arm_label(arm),
                    "method": label(_method(k)),
                    "runs": len(runs),
                    "count": data["count"],
                    "duration_s": data["duration_s"],
                    "tracking_rms_mean_mm": statistics.fmean(rms) if rms else None,
                    "tracking_rms_max_mm": max(rms) if rms else None,
                    "eta0_min": min(eta0) if eta0 else None,
                    "b0": _first(runs, "eta0_bound"),
                    "eta0_time_below_mean_s": _mean(runs, "eta0_time_below_bound_s"),
                    "eta2_min": min(eta2) if eta2 else None,
                    "b2": _first(runs, "eta2_bound"),
                    "alpha_x_mean": _mean(runs, "alpha_x_mean"),
                    "fallback_ticks": _sum(runs, "fallback_ticks"),
                    "unsolved_ticks": _sum(runs, "unsolved_ticks"),
                    "wall_per_tick_us": _median(runs, "wall_time_per_tick_us"),
                    "call_median_us": None if call is None else call["median"],
                    "call_p90_us": None if call is None else call["p90"],
                    "wrapper_median_us": None if wrapper is None else wrapper["median"],
                    "ratio_tick_vs_call": ratio,
                }
            )
    return rows


def _first(runs, name):
    v = _values(runs, name)
    return v[0] if v else None


def _mean(runs, name):
    v = _values(runs, name)
    return statistics.fmean(v) if v else None


def _median(runs, name):
    v = _values(runs, name)
    return statistics.median(v) if v else None


def _sum(runs, name):
    v = _values(runs, name)
    return int(sum(v)) if len(v) == len(runs) and runs else None


def _f(x, digits: int, suffix: str = "") -> str:
    return "-" if x is None else f"{x:.{digits}f}{suffix}"


def _i(x) -> str:
    return "-" if x is None else str(x)


_HEADER = (
    "| arm (starts x s) | method | tracking rms [mm] mean (worst) | eta0 min (b0) "
    "| time below b0 [s] | eta2 min (b2) | alpha_x [m/rad] | fallback / unsolved ticks "
    "| wall per tick [us] | its call [us] median / p90 | our wrapper [us] | ours / its call |"
)


def table(rows: list[dict]) -> str:
    """The markdown table of :func:`peers_rows`."""
    lines = [_HEADER, "|---" * _HEADER.count(" | ") + "|---|"]
    for r in rows:
        runs = f"{r['runs']}" if r["runs"] == r["count"] else f"{r['runs']} of {r['count']}"
        cells = [
            f"{r['arm']} ({runs} x {r['duration_s']:g})",
            r["method"],
            f"{_f(r['tracking_rms_mean_mm'], 4)} ({_f(r['tracking_rms_max_mm'], 4)})",
            f"{_f(r['eta0_min'], 4)} ({_f(r['b0'], 3)})",
            _f(r["eta0_time_below_mean_s"], 3),
            f"{_f(r['eta2_min'], 4)} ({_f(r['b2'], 3)})",
            _f(r["alpha_x_mean"], 4),
            f"{_i(r['fallback_ticks'])} / {_i(r['unsolved_ticks'])}",
            _f(r["wall_per_tick_us"], 0),
            f"{_f(r['call_median_us'], 1)} / {_f(r['call_p90_us'], 1)}",
            _f(r["wrapper_median_us"], 1),
            _f(r["ratio_tick_vs_call"], 2, "x"),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def _source(path: str, data: dict) -> str:
    p = data.get("provenance", {})
    commit = (p.get("commit") or "?")[:12] + (" (dirty)" if p.get("dirty") else "")
    return f"`{path}`: commit {commit}, {p.get('date', '?')}"


def peers_markdown(
    starts: list[dict], bench: dict | None, sources: list[str], bench_source: str | None
) -> str:
    """The table and what it is read from (``sources``: the starts files' names)."""
    lines = [
        table(peers_rows(starts, bench)),
        "Each row: `redres compare --methods 2,diffik,diffik_system,pink --starts K` on that "
        "arm, over its K random starts: the tracking error's rms (mean over the starts, the "
        "worst start), the lowest eta0 and eta2 of any start (their bounds), the time below "
        "b0 (mean), alpha_x's mean (mean), the fallback and unsolved ticks (summed), the wall "
        "time per control tick (median; the whole diagram's on a shared machine, not a speed "
        "figure). The speed figures are the peers bench's (`experiments/bench/peers.py`, one "
        "run, interleaved): each method's own call as its users pay it (ours: "
        "`TaskQp.solve`), our wrapper around it, and our tick / its call (ratio of medians).",
        "",
        "Sources:",
        "",
    ]
    lines += [f"- {_source(path, d)}" for path, d in zip(sources, starts, strict=True)]
    if bench is not None:
        lines.append(f"- {_source(bench_source or '?', bench)}")
    return "\n".join(lines) + "\n"


def replace_section(text: str, section: str, where: str = "README") -> str:
    """``text`` with the lines between :data:`BEGIN` and :data:`END` replaced by
    ``section``; ValueError when the markers are missing or out of order."""
    begin, end = text.find(BEGIN), text.find(END)
    if begin < 0 or end < 0 or end < begin or text.count(BEGIN) != 1 or text.count(END) != 1:
        raise ValueError(f"{where}: needs one line {BEGIN} and, after it, one line {END}")
    head = text[: begin + len(BEGIN)]
    return head + "\n" + section.rstrip("\n") + "\n" + text[end:]


def _load(path: Path, what: str) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{what} {path}: {e}") from None


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m redres.experiments.peers_table")
    parser.add_argument("starts", nargs="+", type=Path, help="starts.json files, one per arm")
    parser.add_argument("--bench", type=Path, help="a peers bench JSON (one arm or every arm)")
    parser.add_argument("--out", type=Path, help="the markdown file to write")
    parser.add_argument("--readme", type=Path, help="a README with the peers-table markers")
    args = parser.parse_args(argv)
    try:
        starts = [_load(p, "starts file") for p in args.starts]
        for p, d in zip(args.starts, starts, strict=True):
            if not {"starts", "methods", "count", "duration_s"} <= set(d):
                raise ValueError(f"starts file {p}: not a starts.json (redres compare --starts)")
        bench = _load(args.bench, "peers bench") if args.bench else None
        text = peers_markdown(
            starts, bench, [str(p) for p in args.starts], args.bench and str(args.bench)
        )
        readme = None
        if args.readme is not None:
            readme = replace_section(_load_text(args.readme), text, str(args.readme))
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.out is not None:
        atomic_write_text(args.out, text)
    if readme is not None:
        atomic_write_text(args.readme, readme)
    if args.out is None and args.readme is None:
        print(text, end="")
    return 0


def _load_text(path: Path) -> str:
    try:
        return path.read_text()
    except OSError as e:
        raise ValueError(f"{path}: {e}") from None


if __name__ == "__main__":
    raise SystemExit(main())
