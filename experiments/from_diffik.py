"""The figures of the how-to "From Drake's DiffIK to redres" and of how far each slacked
row gives, measured by running ``docs/examples/from_diffik.py`` as written.

    python -m redres.experiments.from_diffik [--quick] [--out DIR]
    python -m redres.experiments.from_diffik --write [--docs docs]

The first measures and writes ``DIR/from_diffik.json`` (default ``results/from_diffik``);
the second writes the pages' generated parts from the committed
``docs/howto/data/from_diffik.json`` (between the markers of ``docs/howto/from_diffik.md``
and ``docs/howto/tasks.md``), measuring nothing. It runs in a checkout: the example is
the user's script under ``docs/examples``, loaded from there.

**The comparison** (``comparison``): the example's two trajectories (a reachable
pick-and-place, a line that leaves the reach), each run with Drake's
``DifferentialInverseKinematicsIntegrator`` and with our pose task (``compare``).

**The pose task's defaults** (``defaults``): our controller alone on the cases of
:func:`stress_cases` -- lines past the reach in several directions and at several speeds,
a target far outside the workspace, a step of the target past the reach, an orientation
the wrist cannot reach -- with the pose task's own singular-region slack weight and with
the paper's (``singular_region_slack_weight=None``: the controller's w0), each with and
without ``controller.solver.polish_active``. Per case: how far eta0 went below b0 and
eta2 below b2 (from the controller's ``measures``), and the errors at the end.

**The plate task** (``plate``): the paper's run (the default configuration) for
:data:`PLATE_DURATION`, its summary's tracking error and bounds: how far its slacked rows
give in the run they were chosen for.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib.util
import json
import math
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix

from redres.diagrams.config import Config
from redres.diagrams.run import simulate
from redres.diagrams.scenario import resolve_scenario
from redres.experiments.outputs import atomic_write_text, write_json
from redres.experiments.pages import between_markers, measured_sentence, wall_time
from redres.experiments.provenance import provenance
from redres.systems.qp_controller import ControllerConfig
from redres.systems.tasks import PoseTask

__all__ = [
    "DATA",
    "EXAMPLE",
    "StepPose",
    "comparison_page",
    "defaults_section",
    "give_table",
    "load_example",
    "measure",
    "stress_cases",
    "tasks_page",
]

#: The user's script the figures are the output of (in the checkout).
EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "from_diffik.py"
#: Where the committed figures are, under the docs folder, and the pages written from them.
DATA = Path("howto") / "data" / "from_diffik.json"
COMPARISON_PAGE = Path("howto") / "from_diffik.md"
TASKS_PAGE = Path("howto") / "tasks.md"
#: The lines between which each generated part sits, by its name.
MARKERS = {
    "comparison": ("<!-- from-diffik-comparison -->", "<!-- /from-diffik-comparison -->"),
    "defaults": ("<!-- from-diffik-defaults -->", "<!-- /from-diffik-defaults -->"),
    "give": ("<!-- row-give -->", "<!-- /row-give -->"),
}

#: The lines past the reach: their directions in W, and speeds [m/s].
LINE_DIRECTIONS = {
    "forward": (1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "up": (0.0, 0.0, 1.0),
    "down": (0.0, 0.0, -1.0),
    "diagonal": (1.0, 1.0, 1.0),
}
LINE_SPEEDS = (0.05, 0.2, 0.5, 1.0, 2.0)
QUICK_DIRECTIONS, QUICK_SPEEDS = ("forward", "down"), (0.05, 0.5)
#: [m] each line runs this far, plus 3 s at its speed: it is still moving once the arm is
#: at the edge of its reach; then its end is held for HOLD.
LINE_LENGTH, HOLD = 0.8, 2.0
#: [s] the paper's run (the plate task).
PLATE_DURATION, QUICK_PLATE_DURATION = 30.0, 10.0


def load_example(path: Path = EXAMPLE):
    """The example script as a module (its functions run as the user's script runs
    them)."""
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: the example is not there (the figures are measured in a checkout)"
        )
    name = "from_diffik_example"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # its dataclasses look their module up there
    spec.loader.exec_module(module)
    return module


class StepPose:
    """A target that rests at ``X_before`` until ``t_step`` [s], then at ``X_after``
    (its velocity zero): a trajectory as ``PoseTrajectorySource`` reads one, ending at
    ``end`` [s]."""

    def __init__(self, X_before: RigidTransform, X_after: RigidTransform, t_step: float,
                 end: float) -> None:  # fmt: skip
        self._before, self._after, self._t, self._end = X_before, X_after, t_step, end

    def start_time(self) -> float:
        return 0.0

    def end_time(self) -> float:
        return self._end

    def GetPose(self, t: float) -> RigidTransform:
        return self._before if t < self._t else self._after

    def GetVelocity(self, t: float) -> np.ndarray:
        return np.zeros(6)


@dataclasses.dataclass
class Case:
    """One target of the defaults' test: its trajectory, how long it is run [s], and
    whether the target's orientation changes (the cone is then asked for what the
    target turns it to, not only held)."""

    name: str
    trajectory: object
    duration: float
    kind: str
    turns: bool = False
    speed: float | None = None  # [m/s] a line's
    direction: str | None = None


def stress_cases(example, quick: bool = False) -> list[Case]:
    """The targets the pose task's defaults are held against (module docstring)."""
    X0 = example.ready_pose(example.add_panda())
    cases = []
    directions = QUICK_DIRECTIONS if quick else tuple(LINE_DIRECTIONS)
    for name in directions:
        for speed in QUICK_SPEEDS if quick else LINE_SPEEDS:
            duration = (LINE_LENGTH + 3.0 * speed) / speed
            line = example.line_past_reach(X0, LINE_DIRECTIONS[name], speed, duration)
            cases.append(
                Case(f"line {name} {speed:g} m/s", line, duration + HOLD, "line",
                     speed=speed, direction=name)
            )  # fmt: skip
    far = RigidTransform(X0.rotation(), [3.0, 0.0, 0.5])  # [m] 2.7 m from the hand
    cases.append(Case("far outside the workspace", StepPose(far, far, 0.0, 12.0), 12.0, "far"))
    edge = RigidTransform(X0.rotation(), X0.translation() + [0.6, 0.0, 0.0])
    cases.append(Case("a step 0.6 m forward", StepPose(X0, edge, 0.5, 8.0), 8.0, "step"))
    # The hand turned 2.5 rad about W's y where it is: pointing up and back toward the
    # base, which Drake's InverseKinematics finds no posture for.
    R = RotationMatrix.MakeYRotation(-2.5) @ X0.rotation()
    wrist = StepPose(X0, RigidTransform(R, X0.translation()), 0.5, 6.0)
    cases.append(Case("an orientation out of the wrist's reach", wrist, 6.0, "wrist", turns=True))
    return cases


#: The two singular-region slack weights compared: the pose task's own, and the
#: controller section's (the paper's w0).
WEIGHTS = {"pose_task": PoseTask.Config().singular_region_slack_weight, "paper": None}


def defaults_section(example, quick: bool = False) -> dict:
    """Every case of :func:`stress_cases` with each weight of :data:`WEIGHTS`, with and
    without ``polish_active`` (module docstring)."""
    c = ControllerConfig()
    out = {
        "b0": c.b0,
        "b2": c.b2,
        # eta0's give the solver's tolerance allows on its own: the row's residual up
        # to eps_abs [1/s] lets eta0 settle eps_abs / k0 below b0.
        "solver_tolerance": c.solver.eps_abs / c.k0,
        "w0": {name: (c.w0 if w is None else w) for name, w in WEIGHTS.items()},
        "cases": [],
    }
    plant = example.add_panda()
    for case in stress_cases(example, quick):
        for weight_name, weight in WEIGHTS.items():
            task = PoseTask(PoseTask.Config(singular_region_slack_weight=weight))
            for polish in (False, True):
                controller = ControllerConfig()
                controller.solver.polish_active = polish
                built = example.redres_diagram(case.trajectory, example.READY, task, controller)
                run = example.simulate(built, example.READY, case.duration)
                e = example.evaluate(plant, case.trajectory, run)
                out["cases"].append(
                    {
                        "case": case.name,
                        "kind": case.kind,
                        "direction": case.direction,
                        "speed_m_s": case.speed,
                        "target_turns": case.turns,
                        "weight": weight_name,
                        "polish_active": polish,
                        "eta0_min_minus_b0": float(np.min(run.measures.eta0) - c.b0),
                        "eta0_min_minus_b0_at_q": float(e.eta0.min() - c.b0),
                        "eta2_min_minus_b2": float(np.min(run.measures.eta2) - c.b2),
                        "end_position_error_mm": float(e.position_error[-1] * 1e3),
                        "end_orientation_error_deg": float(np.degrees(e.orientation_error[-1])),
                        "fallbacks": run.fallbacks,
                    }
                )
    return out


def plate_section(duration: float) -> dict:
    """The paper's run for ``duration`` [s] (module docstring)."""
    config = Config()
    config.simulation.duration = duration
    s = simulate(resolve_scenario(config)).summary
    c = config.controller
    return {
        "duration_s": duration,
        "settle_time_s": s.settle_time_s,
        "tracking_rms_mm": s.tracking_error_after_settle_m.rms * 1e3,
        "tracking_max_mm": s.tracking_error_after_settle_m.max * 1e3,
        "eta0_min_minus_b0": s.eta0.min - c.b0,
        "eta2_min_minus_b2": s.eta2.min - c.b2,
        "w1": c.w1,
        "w2": c.w2,
        "k1": c.k1,
    }


def measure(quick: bool = False, example=None) -> dict:
    """Every section (module docstring), with the provenance and the wall time."""
    started = time.perf_counter()
    example = load_example() if example is None else example
    data = {
        "provenance": provenance(),
        "quick": quick,
        "comparison": {name: example.compare(name) for name in ("reachable", "past-reach")},
        "line": {"speed_m_s": example.LINE_SPEED, "direction": "forward"},
        "defaults": defaults_section(example, quick),
        "plate": plate_section(QUICK_PLATE_DURATION if quick else PLATE_DURATION),
    }
    data["wall_s"] = time.perf_counter() - started
    return data


# ------------------------------------------------------------------ the pages
def _source_line(data: dict) -> str:
    return (
        "Generated by `python -m redres.experiments.from_diffik --write` from "
        "[from_diffik.json](data/from_diffik.json), which `python -m "
        "redres.experiments.from_diffik --out docs/howto/data` measures again "
        f"({wall_time(data['wall_s'])} here). " + measured_sentence(data)
    )


def _mm(x: float) -> str:
    return f"{x:.3f}" if x < 10 else f"{x:.1f}"


def comparison_table(data: dict) -> str:
    """Both controllers on both trajectories: eta0's lowest and its time below b0, the
    errors while the target is reachable and at the end."""
    lines = [
        "| trajectory | controller | eta0 min | time below b0 [s] | position rms / max "
        "while reachable [mm] | orientation rms / max while reachable [deg] | position "
        "error at the end [mm] |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]
    names = {"drake": "Drake's DiffIK", "redres": "redres, `PoseTask()`"}
    trajectories = {"reachable": "reachable pick-and-place", "past-reach": "line past the reach"}
    for key, label in trajectories.items():
        r = data["comparison"][key]
        for controller, name in names.items():
            s = r[controller]
            lines.append(
                f"| {label} | {name} | {s['eta0_min']:.4f} | {s['eta0_below_b0_s']:.2f} | "
                f"{_mm(s['position_rms_mm'])} / {_mm(s['position_max_mm'])} | "
                f"{s['orientation_rms_deg']:.3f} / {s['orientation_max_deg']:.3f} | "
                f"{_mm(s['end_position_error_mm'])} |"
            )
    return "\n".join(lines)


def comparison_sentence(data: dict) -> str:
    r = data["comparison"]["past-reach"]
    speed = data["line"]["speed_m_s"]
    leave, b0 = r["leaves_reach_s"], r["b0"]
    drake, ours = r["drake"], r["redres"]
    below = drake["first_below_b0_s"]
    return (
        f"On the line (forward at {speed:g} m/s from the ready pose), the target leaves the "
        f"arm's reach at {leave:.2f} s, {leave * speed:.3f} m along it (Drake's "
        "`InverseKinematics` finds no posture beyond). Drake's DiffIK follows it to the edge: "
        f"its eta0 falls below b0 = {b0:g} at {below:.2f} s and to {drake['eta0_min']:.4f}, "
        "the arm stretched out. Ours holds eta0 at or above b0 at every sample (lowest "
        f"{ours['eta0_min']:.4f}, {ours['fallbacks']} fallbacks) and tracks wherever it can: "
        "what it gives up, near the edge, is the part of the reach where eta0 < b0."
    )


def comparison_part(data: dict) -> str:
    """What goes between the comparison's markers."""
    return "\n".join(
        [_source_line(data), "", comparison_table(data), "", comparison_sentence(data)]
    )


def _worst(cases: list[dict], key: str, **where) -> dict:
    chosen = [c for c in cases if all(c[k] == v for k, v in where.items())]
    return min(chosen, key=lambda c: c[key])


def defaults_table(section: dict) -> str:
    """Per case, eta0 min - b0 with each weight, polish_active off and on."""
    by_case: dict[str, dict] = {}
    for c in section["cases"]:
        by_case.setdefault(c["case"], {})[(c["weight"], c["polish_active"])] = c
    w = section["w0"]
    lines = [
        f"| target | pose task's w0 = {w['pose_task']:.0e} | with `polish_active` | paper's "
        f"w0 = {w['paper']:.0e} | with `polish_active` |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, runs in by_case.items():
        cells = [
            f"{runs[(weight, polish)]['eta0_min_minus_b0']:+.1e}"
            for weight in ("pose_task", "paper")
            for polish in (False, True)
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def defaults_part(data: dict) -> str:
    """What goes between the defaults' markers."""
    section = data["defaults"]
    cases = section["cases"]
    ours = _worst(cases, "eta0_min_minus_b0", weight="pose_task")
    paper = _worst(cases, "eta0_min_minus_b0", weight="paper")
    fallbacks = sum(c["fallbacks"] for c in cases)
    return "\n".join(
        [
            "eta0 min - b0 over each run, from the controller's `measures` at every tick "
            f"(b0 = {section['b0']:g}); {len(cases)} runs, {fallbacks} fallbacks in all. "
            f"With the pose task's weight eta0 went at most "
            f"{_below(ours['eta0_min_minus_b0'], 'b0')} ({ours['case']}"
            f"{', polish_active' if ours['polish_active'] else ''}), within the solver's own "
            f"tolerance, eps_abs / k0 = {section['solver_tolerance']:.0e}; with the paper's, "
            f"{_below(paper['eta0_min_minus_b0'], 'b0')} ({paper['case']}"
            f"{', polish_active' if paper['polish_active'] else ''}).",
            "",
            defaults_table(section),
        ]
    )


def _below(difference: float, bound: str) -> str:
    """``measure - bound`` in words: how far below, or never below."""
    if difference < 0:
        return f"{-difference:.1e} below {bound}"
    return f"never below {bound} ({difference:.1e} above at the closest)"


def _degrees_past(eta2_minus_b2: float, b2: float) -> float:
    """How far past the cone's half-angle [deg] eta2 = b2 + eta2_minus_b2 is."""
    cosine = min(1.0, max(-1.0, b2 + eta2_minus_b2))
    return math.degrees(math.acos(cosine) - math.acos(b2))


def give_table(data: dict) -> str:
    """How far each slacked row gave in the runs measured: the worst of each (the
    defaults' cases at the pose task's weight, the comparison, the paper's run)."""
    d = data["defaults"]
    cases = [c for c in d["cases"] if c["weight"] == "pose_task"]
    paper = [c for c in d["cases"] if c["weight"] == "paper"]
    bound = _worst(cases, "eta0_min_minus_b0")
    bound_paper = _worst(paper, "eta0_min_minus_b0")
    cone = _worst(cases, "eta2_min_minus_b2", target_turns=False)
    wrist = _worst(cases, "eta2_min_minus_b2", target_turns=True)
    lines = [c for c in cases if c["kind"] == "line"]
    turned = max(lines, key=lambda c: c["end_orientation_error_deg"])
    reach = data["comparison"]["reachable"]["redres"]
    plate = data["plate"]
    b2 = d["b2"]
    rows = [
        (
            "singular-region bound (pose task)",
            f"{d['w0']['pose_task']:.0e}",
            f"eta0 {_below(bound['eta0_min_minus_b0'], 'b0')} at worst ({bound['case']}); "
            f"{_below(bound_paper['eta0_min_minus_b0'], 'b0')} with the paper's w0 = "
            f"{d['w0']['paper']:.0e} ({bound_paper['case']})",
        ),
        (
            "singular-region bound (plate task)",
            f"{d['w0']['paper']:.0e}",
            f"eta0 {_below(plate['eta0_min_minus_b0'], 'b0')} in the paper's run "
            f"({plate['duration_s']:g} s): the bound is not reached there",
        ),
        (
            "orientation cone",
            f"{plate['w2']:.0e}",
            f"{_degrees_past(cone['eta2_min_minus_b2'], b2):.2f} deg past its half-angle at "
            f"worst ({cone['case']}); a target turned where the wrist cannot follow asks for "
            f"more: {_degrees_past(wrist['eta2_min_minus_b2'], b2):.0f} deg past it when the "
            "target turns",
        ),
        (
            "pose task, position rows",
            f"{PoseTask.Config().position_slack_weight:.0e}",
            f"{_mm(reach['position_rms_mm'])} mm rms, {_mm(reach['position_max_mm'])} mm at "
            f"most on the reachable pick-and-place; {wrist['end_position_error_mm']:.0f} mm "
            f"off at the end of {wrist['case']} (the cone, weighted above them, turns the "
            "hand toward the target's axis)",
        ),
        (
            "pose task, orientation rows",
            f"{PoseTask.Config().orientation_slack_weight:.0e}",
            f"{reach['orientation_rms_deg']:.3f} deg rms, {reach['orientation_max_deg']:.3f} deg "
            f"at most on the pick-and-place; {turned['end_orientation_error_deg']:.1f} deg at "
            f"the end of {turned['case']} (given to the position rows and the bound)",
        ),
        (
            "plate task, tracking",
            f"{plate['w1']:.0e}",
            f"{_mm(plate['tracking_rms_mm'])} mm rms, {_mm(plate['tracking_max_mm'])} mm at "
            f"most after {plate['settle_time_s']:g} s of the paper's run",
        ),
    ]
    out = ["| row | slack weight | how far it gave in the runs measured |", "| --- | --- | --- |"]
    out += [f"| {row} | {weight} | {gave} |" for row, weight, gave in rows]
    return "\n".join(out)


def give_part(data: dict) -> str:
    """What goes between the give's markers (on the tasks page)."""
    return "\n".join(
        [
            "Measured by `python -m redres.experiments.from_diffik` (the cases of "
            "[From Drake's DiffIK](from_diffik.md), at the defaults, and the paper's run), "
            "from [from_diffik.json](data/from_diffik.json). " + measured_sentence(data),
            "",
            give_table(data),
        ]
    )


def comparison_page(docs: Path) -> str:
    """docs/howto/from_diffik.md with the comparison and the defaults of the committed
    JSON between their markers (ValueError without them, once each)."""
    data = json.loads((docs / DATA).read_text())
    page = docs / COMPARISON_PAGE
    text = between_markers(page.read_text(), page, MARKERS["comparison"], comparison_part(data))
    return between_markers(text, page, MARKERS["defaults"], defaults_part(data))


def tasks_page(docs: Path) -> str:
    """docs/howto/tasks.md with how far each row gives, from the committed JSON."""
    data = json.loads((docs / DATA).read_text())
    page = docs / TASKS_PAGE
    return between_markers(page.read_text(), page, MARKERS["give"], give_part(data))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m redres.experiments.from_diffik")
    parser.add_argument("--quick", action="store_true", help="fewer cases, a shorter paper run")
    parser.add_argument("--out", type=Path, default=Path("results/from_diffik"))
    parser.add_argument(
        "--write", action="store_true", help="write DOCS' pages from the committed JSON"
    )
    parser.add_argument("--docs", type=Path, default=Path("docs"))
    args = parser.parse_args(argv)
    if args.write:
        try:
            pages = {COMPARISON_PAGE: comparison_page(args.docs), TASKS_PAGE: tasks_page(args.docs)}
        except (OSError, KeyError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        for path, text in pages.items():
            atomic_write_text(args.docs / path, text)
        return 0
    try:
        data = measure(args.quick)
    except FileNotFoundError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    write_json(args.out / "from_diffik.json", data)
    print(comparison_sentence(data))
    return 0


if __name__ == "__main__":
    sys.exit(main())
