"""How precise the controller's command is: OSQP's command against the exact solution of
the same QP, tick by tick, in closed loops with and without rows at their bound.

    python -m redres.experiments.bench.precision [--quick] [--out DIR]
    python -m redres.experiments.bench.precision --write [--docs docs]

The first measures and writes ``DIR/precision.json`` (default ``results/precision``)
and ``DIR/precision.md``, its table; the second writes the site's pages from the
committed ``docs/explanation/data/precision.json`` (the page ``data/precision.md`` and
the sentence of ``explanation/method.md``), measuring nothing. ``redres bench`` measures
the same section into bench.json (``precision``).

**The closed loop** is the run's own (``BuildTracingDiagram`` and Drake's Simulator,
OSQP's commands driving the arm), of each scenario of :data:`SCENARIOS`. An observer
stands in for the controller's tick: it calls the tick, returns what it returned, and
copies the program OSQP was given -- the Hessian, the linear term, the stacked rows and
their bounds, read back from the ``MathematicalProgram`` -- with the state and OSQP's
solution. **The exact solution** of each copied QP (:func:`exact_solution`): daqp, an
active-set solver (the ``peers`` extra), finds the active set, the KKT system of that
set is solved with numpy, and its KKT conditions are checked (:func:`kkt_residual`).

**Per tick**: the command's error ``|qdot - qdot_exact|`` [rad/s] and its relative error
``|qdot - qdot_exact| / max(|qdot_exact|, FLOOR)``, ``|.|`` the largest joint's; the
ticks split by whether an inequality row (the singular-region row, the orientation row,
a joint bound) is at its bound in the exact solution. On the ticks where neither the
exact solution nor OSQP's has a row at its bound, the error is held against the bound
OSQP's termination criteria imply (:func:`inactive_tolerance`).

**The settings** of :data:`SETTINGS` are replayed on the same task states (the same rows),
each warm-started from its own previous solution as in a run; the shipped setting's
replay gives the loop's commands to the bit (``replay_matches_loop``). Their ticks
(``TaskQp.step``: the QP's update, OSQP, the polish, the status) are timed beside the
shipped setting's on a sample of the ticks, one call at a time, every setting in turn
(``experiments.bench.timing.interleaved``, batches of one call), so that the machine's noise
hits them alike; the cost is the ratio of the medians.
**The closed loop with each setting** (not with ``--quick``): each scenario run for
:data:`CLOSED_LOOP_S` with the settings of :data:`CLOSED_LOOP_SETTINGS` driving the
arm, its summary's tracking error, eta0 and eta2.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from redres.diagrams.config import Config
from redres.diagrams.tracing import BuildTracingDiagram, resolve_scenario, simulate
from redres.experiments.bench.size import FULL, QUICK, BenchSize
from redres.experiments.bench.timing import interleaved
from redres.experiments.outputs import atomic_write_text, write_json
from redres.experiments.pages import between_markers, measured_sentence, wall_time
from redres.experiments.provenance import provenance
from redres.experiments.sweep import apply_overrides
from redres.systems.kinematics import ArmKinematics
from redres.systems.qp_controller import STATUS_INDEX, OsqpSettings, TaskQp
from redres.systems.qp_terms import StackedQp
from redres.systems.task_state import TaskState

__all__ = [
    "SCENARIOS",
    "SETTINGS",
    "ExactSolution",
    "TickQp",
    "exact_solution",
    "inactive_tolerance",
    "kkt_residual",
    "main",
    "method_page",
    "observe_closed_loop",
    "precision_page",
    "precision_section",
    "precision_sentence",
    "precision_table",
]

#: [rad/s] the relative error's floor: a command smaller than this is held to it.
FLOOR = 1e-3
#: [1] a row is at its bound in the exact solution within this, relative to max(1, |bound|).
AT_BOUND = 1e-9
#: The status entries that count the rows at their bound (OSQP's view of the tick).
ACTIVE_STATUS = ("singularity_row_active", "orientation_row_active", "joint_limits_active")

#: 0.05 rad off the default start on three joints: the tool starts centimetres off the
#: curve (as tests/diagrams/test_tracing.py's offset start).
_OFFSET = np.array([0.05, -0.05, 0.0, 0.05, 0.0, 0.0, 0.0])  # [rad]


def _offset_start() -> list[float]:
    return [float(v) for v in np.asarray(Config().arm.initial_positions) + _OFFSET]


#: The closed loops: name -> (what it shows, the configuration keys it sets).
SCENARIOS: dict[str, tuple[str, dict]] = {
    "default": ("the paper's task from the default start", {}),
    "paper_start": (
        "from the paper's start posture (eta0 = 0.023 < b0): the singular-region row "
        "lifts eta0 to b0",
        {"arm.start_eta0": 0.023},
    ),
    "tight_cone": (
        "a 2.6-degree cone (b2 = 0.999) about z_T 5 degrees off: the orientation row holds",
        {"controller.b2": 0.999},
    ),
    "velocity_limits": (
        "from centimetres off the curve, the velocity limits at 1 %: joints at their "
        "velocity bound while the tool converges",
        {"controller.velocity_limit_scale": 0.01, "arm.initial_positions": _offset_start()},
    ),
    "acceleration_limits": (
        "from centimetres off the curve, joint accelerations limited to 0.05 rad/s^2: the "
        "joint bounds tightened by the limit",
        {"controller.joint_acceleration_limit": 0.05, "arm.initial_positions": _offset_start()},
    ),
    "bound_above_start": (
        "b0 = 0.115 above the start's 0.109: the singular-region row held against the "
        "curve, its slack and tracking's giving",
        {"controller.b0": 0.115},
    ),
}

#: The solver settings compared: name -> the ``controller.solver`` fields they set. The
#: second solve ("polishing_on_active_ticks": OSQP again, polishing on, from the first
#: solution, on the ticks whose first solution has a row at its bound) is built here
#: from two ticks (``_SecondSolve``), not a setting of the library.
SETTINGS: dict[str, dict] = {
    "shipped": {},
    "polish_active": {"polish_active": True},
    "polishing": {"polishing": True},
    "polishing_on_active_ticks": {},
    "eps_1e-5": {"eps_abs": 1e-5, "eps_rel": 1e-5},
    "eps_1e-6": {"eps_abs": 1e-6, "eps_rel": 1e-6},
    "eps_1e-6_polishing": {"eps_abs": 1e-6, "eps_rel": 1e-6, "polishing": True},
    "check_5_polishing": {"polishing": True, "check_termination": 5},
    "precise": dataclasses.asdict(OsqpSettings.precise()),
}
#: [s] the closed loops of each setting (not with --quick), and those settings.
CLOSED_LOOP_S = 60.0
CLOSED_LOOP_SETTINGS = ("shipped", "polish_active", "polishing")


# ------------------------------------------------------------------ the exact solution
@dataclass(frozen=True)
class TickQp:
    """One tick's QP as OSQP got it: minimise ``0.5 x^T H x + b^T x`` subject to
    ``lower <= A x <= upper``; ``x = [qdot [rad/s], slacks]``, the first ``num_joints``
    entries qdot."""

    H: np.ndarray
    b: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    num_joints: int

    @property
    def equality(self) -> np.ndarray:
        """The rows whose bounds are equal (equalities: never "at a bound")."""
        return self.lower == self.upper


def program_qp(program: StackedQp, num_joints: int) -> TickQp:
    """The QP of ``program``'s MathematicalProgram as it stands (its last update), read
    back from the program's costs and its one linear constraint (ValueError for a
    program of another shape)."""
    prog = program.prog
    if (
        len(prog.quadratic_costs()) != 1
        or len(prog.linear_costs()) > 1
        or len(prog.linear_constraints()) != 1
        or prog.linear_equality_constraints()
        or prog.bounding_box_constraints()
    ):
        raise ValueError("the program is not one quadratic cost and one linear constraint")
    quadratic = prog.quadratic_costs()[0].evaluator()
    b = np.array(quadratic.b())
    for cost in prog.linear_costs():
        b = b + cost.evaluator().a()
    constraint = prog.linear_constraints()[0].evaluator()
    return TickQp(
        np.array(quadratic.Q()),
        b,
        np.array(constraint.GetDenseA()),
        np.array(constraint.lower_bound()),
        np.array(constraint.upper_bound()),
        num_joints,
    )


@dataclass(frozen=True)
class ExactSolution:
    """The exact solution of a TickQp: ``x``; ``multipliers`` with ``H x + b + A^T
    multipliers = 0`` (> 0: the row at its upper bound, < 0: at its lower); ``active``:
    the inequality rows at their bound (within AT_BOUND); ``kkt``: :func:`kkt_residual`."""

    x: np.ndarray
    multipliers: np.ndarray
    active: np.ndarray
    kkt: float


def _relative_gaps(qp: TickQp, Ax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(Ax - lower, upper - Ax)`` over max(1, |bound|); inf where the bound is."""
    gaps = []
    for bound, sign in ((qp.lower, 1.0), (qp.upper, -1.0)):
        gap = np.full(Ax.size, np.inf)
        finite = np.isfinite(bound)
        gap[finite] = sign * (Ax[finite] - bound[finite]) / np.maximum(1.0, np.abs(bound[finite]))
        gaps.append(gap)
    return gaps[0], gaps[1]


def kkt_residual(qp: TickQp, x: np.ndarray, multipliers: np.ndarray) -> float:
    """The largest residual of the KKT conditions of ``qp`` at ``(x, multipliers)``:
    stationarity ``|H x + b + A^T multipliers|`` over ``max(1, |H x|, |b|)``; a row
    beyond its bound, over ``max(1, |bound|)``; a multiplier of the wrong sign, or on a
    row off the bound its sign names (complementarity), over ``max(1, |multipliers|)``
    times how far the row is from that bound (at most 1)."""
    Hx = qp.H @ x
    stationarity = np.max(np.abs(Hx + qp.b + qp.A.T @ multipliers)) / max(
        1.0, np.max(np.abs(Hx)), np.max(np.abs(qp.b))
    )
    lower_gap, upper_gap = _relative_gaps(qp, qp.A @ x)
    feasibility = max(0.0, -float(np.min(lower_gap)), -float(np.min(upper_gap)))
    inequality = ~qp.equality
    off = np.maximum(multipliers, 0.0) * np.minimum(np.abs(upper_gap), 1.0) + np.maximum(
        -multipliers, 0.0
    ) * np.minimum(np.abs(lower_gap), 1.0)
    scale = max(1.0, float(np.max(np.abs(multipliers))))
    complementarity = float(np.max(off[inequality], initial=0.0)) / scale
    return float(max(stationarity, feasibility, complementarity))


def exact_solution(qp: TickQp) -> ExactSolution:
    """``qp`` solved exactly: daqp's active set (tolerances 1e-12), the KKT system of that
    set solved with numpy (ImportError without daqp, the ``peers`` extra; RuntimeError
    when daqp finds no solution)."""
    import daqp

    sense = np.where(qp.equality, 5, 0).astype(np.int32)  # 5: an equality
    _, _, flag, info = daqp.solve(
        qp.H, qp.b, qp.A, qp.upper, qp.lower, sense, primal_tol=1e-12, dual_tol=1e-12
    )
    if flag != 1:
        raise RuntimeError(f"daqp: exit flag {flag}")
    lam = np.asarray(info["lam"], dtype=float)
    working = qp.equality | (lam != 0.0)
    bound = np.where(lam > 0, qp.upper, qp.lower)[working]
    A_w = qp.A[working]
    nx, k = qp.H.shape[0], int(working.sum())
    kkt = np.zeros((nx + k, nx + k))
    kkt[:nx, :nx] = qp.H
    kkt[:nx, nx:] = A_w.T
    kkt[nx:, :nx] = A_w
    z = np.linalg.solve(kkt, np.concatenate((-qp.b, bound)))
    x = z[:nx]
    multipliers = np.zeros(qp.A.shape[0])
    multipliers[working] = z[nx:]
    lower_gap, upper_gap = _relative_gaps(qp, qp.A @ x)
    active = (np.minimum(np.abs(lower_gap), np.abs(upper_gap)) <= AT_BOUND) & ~qp.equality
    return ExactSolution(x, multipliers, active, kkt_residual(qp, x, multipliers))


def inactive_tolerance(qp: TickQp, primal_residual: float, dual_residual: float) -> float:
    """[rad/s] How far a solution whose residuals are ``primal_residual`` (``|A x - z|``)
    and ``dual_residual`` (``|H x + b + A^T y|``, both infinity norms, unscaled: OSQP's
    own at its stop) may be from the exact one, its command from the exact command, on
    a tick where no inequality row is at its bound nor carries a multiplier.

    Then only the equalities carry multipliers, so ``(x - x*, y - y*) = K^-1 (r_d, r_p)``
    with K the KKT matrix of the equalities, and the command's error is at most
    ``|K^-1[qdot, x]| dual_residual + |K^-1[qdot, equalities]| primal_residual`` (rows'
    absolute sums: infinity norms)."""
    eq = qp.equality
    nx, k, n = qp.H.shape[0], int(eq.sum()), qp.num_joints
    K = np.zeros((nx + k, nx + k))
    K[:nx, :nx] = qp.H
    K[:nx, nx:] = qp.A[eq].T
    K[nx:, :nx] = qp.A[eq]
    inverse = np.linalg.inv(K)[:n]
    to_x = np.sum(np.abs(inverse[:, :nx]), axis=1).max()
    to_rows = np.sum(np.abs(inverse[:, nx:]), axis=1).max() if k else 0.0
    return float(to_x * dual_residual + to_rows * primal_residual)


# ------------------------------------------------------------------ the closed loop
@dataclass
class ObservedTick:
    """What one tick of the closed loop solved and commanded."""

    state: TaskState
    qp: TickQp
    qdot: np.ndarray  # [rad/s] the command
    status: np.ndarray  # STATUS_NAMES
    previous_commands: tuple | None
    primal_residual: float  # OSQP's at its stop (unscaled, infinity norm)
    dual_residual: float
    multipliers: np.ndarray  # OSQP's y (one per row)


class TickObserver:
    """Stands in for ``qp.step`` (the controller calls ``tick.step``): calls it, returns
    what it returned, and keeps a copy of the QP it solved, its state, OSQP's solution
    and the command (of the ticks that did not fall back)."""

    def __init__(self, qp: TaskQp) -> None:
        if qp.clear_program is not None:
            raise ValueError("the observer reads one program: a run without collision rows")
        self._qp = qp
        self._step = qp.step
        self.ticks: list[ObservedTick] = []
        qp.step = self

    def __call__(self, state, previous_fallbacks, guess, previous_commands=None):
        if previous_commands is None:
            out = self._step(state, previous_fallbacks, guess)
        else:
            out = self._step(state, previous_fallbacks, guess, previous_commands)
        qdot, status, _ = out
        if status[STATUS_INDEX["solver_success"]] == 1.0:
            details = self._qp.program.result.get_solver_details()
            self.ticks.append(
                ObservedTick(
                    state,
                    program_qp(self._qp.program, self._qp.num_joints),
                    qdot.copy(),
                    status.copy(),
                    None if previous_commands is None else tuple(map(np.copy, previous_commands)),
                    float(details.primal_res),
                    float(details.dual_res),
                    np.array(details.y),
                )
            )
        return out


@dataclass
class ObservedRun:
    """A closed loop's ticks, its arm and its controller's configuration."""

    config: Config
    kin: ArmKinematics
    ticks: list[ObservedTick]
    row_groups: dict[str, np.ndarray]  # status entry -> the rows it counts (bool)


def observe_closed_loop(config: Config) -> ObservedRun:
    """The run of ``config`` (for its duration) with an observer on the controller's tick."""
    scenario = resolve_scenario(config)
    built = BuildTracingDiagram(scenario)
    qp = built.controller.controller.qp
    observer = TickObserver(qp)
    simulator = Simulator(built.diagram)
    ApplySimulatorConfig(config.simulation.simulator, simulator)
    simulator.Initialize()
    simulator.AdvanceTo(config.simulation.duration)
    groups, row = {}, 0
    m = sum(p.size for p in qp.program.pieces)
    for piece in qp.program.pieces:
        if piece.active_status is not None:
            mask = np.zeros(m, dtype=bool)
            mask[row : row + piece.size] = True
            groups[piece.active_status] = mask
        row += piece.size
    return ObservedRun(config, scenario.kin, observer.ticks, groups)


# ------------------------------------------------------------------ the settings
def _settings(name: str) -> OsqpSettings:
    return dataclasses.replace(OsqpSettings(), **SETTINGS[name])


class _SecondSolve:
    """A tick that solves with ``first``, then, when that solution has a row at its bound
    (the status' counts), again with ``second`` from it (its iterations added)."""

    def __init__(self, first: TaskQp, second: TaskQp) -> None:
        self._first, self._second = first, second

    def initial_guess(self) -> np.ndarray:
        return self._first.initial_guess()

    def step(self, state, previous_fallbacks, guess, previous_commands=None):
        qdot, status, x = self._first.step(state, previous_fallbacks, guess, previous_commands)
        if not any(status[STATUS_INDEX[k]] > 0 for k in ACTIVE_STATUS):
            return qdot, status, x
        iterations = status[STATUS_INDEX["solver_iterations"]]
        again = self._second.step(state, previous_fallbacks, x, previous_commands)
        if again[1][STATUS_INDEX["solver_success"]] != 1.0:
            return qdot, status, x
        again[1][STATUS_INDEX["solver_iterations"]] += iterations
        return again


def _tick(run: ObservedRun, name: str):
    """The tick of setting ``name`` on ``run``'s controller."""
    params = run.config.controller
    if name == "polishing_on_active_ticks":
        polished = dataclasses.replace(params.solver, polishing=True)
        return _SecondSolve(
            TaskQp(run.kin, params), TaskQp(run.kin, dataclasses.replace(params, solver=polished))
        )
    return TaskQp(run.kin, dataclasses.replace(params, solver=_settings(name)))


def _replay(run: ObservedRun, tick) -> tuple[np.ndarray, list, np.ndarray, int]:
    """``tick`` along ``run``'s task states (the same rows, the previous commands of the
    loop), warm-started from its own previous solution: its commands (ticks, n; a tick
    that falls back commands its fallback), the guess each tick started from, its
    iterations per tick and how many ticks fell back."""
    guess = tick.initial_guess()
    commands, guesses, iterations, fallbacks = [], [], [], 0
    for t in run.ticks:
        guesses.append(guess)
        qdot, status, guess = tick.step(t.state, 0.0, guess, t.previous_commands)
        commands.append(qdot)
        iterations.append(status[STATUS_INDEX["solver_iterations"]])
        fallbacks += int(status[STATUS_INDEX["fallback"]])
    return np.array(commands), guesses, np.array(iterations), fallbacks


def _stats(values: np.ndarray) -> dict:
    if values.size == 0:
        return {"ticks": 0}
    p50, p90, p99 = np.percentile(values, [50, 90, 99])
    return {
        "ticks": int(values.size),
        "median": float(p50),
        "p90": float(p90),
        "p99": float(p99),
        "max": float(np.max(values)),
    }


def _errors(commands: np.ndarray, exact: np.ndarray, tracking: np.ndarray) -> tuple:
    """Per tick: the command's absolute error [rad/s], its relative error (the largest
    joint's), and the tool velocity's error it makes along the tracking rows, ``|J_t
    (qdot - qdot_exact)|`` [m/s] (``tracking``: each tick's J_t, (ticks, 3, n))."""
    difference = commands - exact
    absolute = np.max(np.abs(difference), axis=1)
    tool = np.max(np.abs(np.einsum("kij,kj->ki", tracking, difference)), axis=1)
    return absolute, absolute / np.maximum(np.max(np.abs(exact), axis=1), FLOOR), tool


def _split(absolute, relative, tool, active: np.ndarray) -> dict:
    return {
        part: {
            "relative": _stats(relative[mask]),
            "absolute_rad_s": _stats(absolute[mask]),
            "tool_velocity_m_s": _stats(tool[mask]),
        }
        for part, mask in (("active", active), ("inactive", ~active))
    }


def _timing(run: ObservedRun, ticks: dict, guesses: dict, count: int, passes: int) -> dict:
    """Each setting's tick timed on ``count`` ticks spread over the run, each from the
    guess its own replay started that tick from: one tick per call, the settings in turn
    (``interleaved`` with batches of one call), each on its own tick of the sample (the
    j-th setting ``j count / settings`` ticks ahead: no call finds the tick's data warm
    from the call before it), the sample gone through ``passes`` times; {median, p10,
    p90} over the calls [us]."""
    sample = np.linspace(0, len(run.ticks) - 1, min(count, len(run.ticks))).astype(int)
    ahead = max(1, sample.size // len(ticks))

    def timed(tick, guess, start: int) -> Callable[[int], object]:
        calls = itertools.count(start)

        def call(_):
            k = sample[next(calls) % sample.size]
            t = run.ticks[k]
            return tick.step(t.state, 0.0, guess[k], t.previous_commands)

        return call

    benchmarks = {
        name: timed(ticks[name], guesses[name], j * ahead) for j, name in enumerate(ticks)
    }
    return interleaved(benchmarks, 1, sample.size * passes)


def measure_scenario(name: str, duration: float, count: int, passes: int):
    """One scenario of SCENARIOS: its closed loop observed, every setting replayed and
    held against the exact solutions, timed (see the module docstring). Returns its
    figures and, for pooling, each setting's per-tick errors and the active ticks."""
    what, keys = SCENARIOS[name]
    config = apply_overrides(Config(), {**keys, "simulation.duration": duration}, name)
    run = observe_closed_loop(config)
    n = run.kin.num_joints
    exact = [exact_solution(t.qp) for t in run.ticks]
    qdot_exact = np.array([e.x[:n] for e in exact])
    active = np.array([e.active.any() for e in exact])
    flagged = np.array(
        [any(t.status[STATUS_INDEX[k]] > 0 for k in ACTIVE_STATUS) for t in run.ticks]
    )
    shipped = np.array([t.qdot for t in run.ticks])
    tracking = np.array([t.qp.A[t.qp.equality, :n] for t in run.ticks])
    # The bound OSQP's residuals imply, on the ticks where no inequality row is at its
    # bound in the exact solution nor carries a multiplier in OSQP's.
    checked = ~active & np.array([not np.any(t.multipliers[~t.qp.equality]) for t in run.ticks])
    over = np.array(
        [
            error / inactive_tolerance(t.qp, t.primal_residual, t.dual_residual)
            for t, error, c in zip(
                run.ticks, _errors(shipped, qdot_exact, tracking)[0], checked, strict=True
            )
            if c
        ]
    )
    ticks = {s: _tick(run, s) for s in SETTINGS}
    settings, guesses, errors = {}, {}, {}
    for s, tick in ticks.items():
        commands, guesses[s], iterations, fallbacks = _replay(run, tick)
        errors[s] = _errors(commands, qdot_exact, tracking)
        settings[s] = {
            **_split(*errors[s], active),
            "mean_iterations": float(np.mean(iterations)),
            "max_iterations": int(np.max(iterations)),
            "fallback_ticks": fallbacks,
        }
        if s == "shipped":
            settings[s]["replay_matches_loop"] = bool(np.array_equal(commands, shipped))
    timing = _timing(run, ticks, guesses, count, passes)
    for s in settings:
        settings[s]["tick_us"] = timing[s]
        settings[s]["ratio_vs_shipped"] = timing[s]["median"] / timing["shipped"]["median"]
    figures = {
        "what": what,
        "keys": keys,
        "duration_s": duration,
        "ticks": len(run.ticks),
        "active_ticks": int(active.sum()),
        "flagged_ticks": int(flagged.sum()),
        "flagged_and_active_ticks": int((active & flagged).sum()),
        "rows_active_ticks": {
            k: int(sum(bool(e.active[mask].any()) for e in exact))
            for k, mask in run.row_groups.items()
        },
        "exact_kkt_max": float(max(e.kkt for e in exact)),
        "inactive_ticks_checked": int(checked.sum()),
        "inactive_error_over_tolerance_max": float(np.max(over, initial=0.0)),
        "settings": settings,
    }
    return figures, errors, active


def closed_loops(duration: float) -> dict:
    """Each scenario run for ``duration`` [s] with each setting of CLOSED_LOOP_SETTINGS
    driving the arm: tracking error rms and max after settling [mm], eta0 and eta2 min,
    alpha_x [m/rad] and eta3 at the end (the posture's progress), mean iterations."""
    out = {}
    for name, (_, keys) in SCENARIOS.items():
        out[name] = {}
        for s in CLOSED_LOOP_SETTINGS:
            solver = {f"controller.solver.{k}": v for k, v in SETTINGS[s].items()}
            config = apply_overrides(
                Config(), {**keys, **solver, "simulation.duration": duration}, name
            )
            summary = simulate(resolve_scenario(config)).summary
            out[name][s] = {
                "tracking_rms_mm": 1e3 * summary.tracking_error_m.rms,
                "tracking_max_after_settle_mm": 1e3 * summary.tracking_error_after_settle_m.max,
                "eta0_min": summary.eta0.min,
                "eta2_min": summary.eta2.min,
                "alpha_x_final": summary.alpha_x.final,
                "eta3_final": summary.eta3.final,
                "mean_iterations": summary.solver.mean_iterations,
            }
    return {"duration_s": duration, "scenarios": out}


def precision_section(size: BenchSize) -> dict:
    """``redres bench``'s ``precision``: every scenario measured (runs of
    ``size.precision_s``, ``size.precision_ticks`` ticks timed ``size.precision_passes``
    times each; unless ``size.quick``, the closed loops of each setting too), and every
    scenario's ticks pooled (``pooled``: per setting, the active and the inactive ticks'
    errors); or why it was skipped (no daqp: the ``peers`` extra)."""
    try:
        import daqp  # noqa: F401
    except ImportError as e:
        return {"skipped": f"the 'peers' extra (daqp) is not installed ({e})"}
    duration, count, passes = size.precision_s, size.precision_ticks, size.precision_passes
    scenarios, errors, actives = {}, [], []
    for name in SCENARIOS:
        scenarios[name], e, a = measure_scenario(name, duration, count, passes)
        errors.append(e)
        actives.append(a)
    active = np.concatenate(actives)
    pooled = {
        s: _split(*(np.concatenate([e[s][i] for e in errors]) for i in range(3)), active)
        for s in SETTINGS
    }
    section = {
        "about": {
            "floor_rad_s": FLOOR,
            "norm": "the largest joint's",
            "at_bound": AT_BOUND,
            "exact": "daqp's active set, its KKT system solved with numpy",
            "duration_s": duration,
            "timed_ticks": count,
            "passes": passes,
            "settings": SETTINGS,
        },
        "scenarios": scenarios,
        "pooled": pooled,
    }
    if not size.quick:
        section["closed_loop"] = closed_loops(CLOSED_LOOP_S)
    return section


# ------------------------------------------------------------------ tables and pages
def _figures(stats: dict, digits: str = ".1e") -> str:
    if not stats.get("ticks"):
        return "-"
    return " / ".join(f"{stats[k]:{digits}}" for k in ("median", "p90", "p99", "max"))


def _setting_rows(name: str, s: dict) -> str:
    a, i = s["active"], s["inactive"]
    return (
        f"| {name} | {_figures(a['relative'])} | {_max(a['absolute_rad_s'])} | "
        f"{_max(a['tool_velocity_m_s'])} | {_figures(i['relative'])} | "
        f"{_max(i['absolute_rad_s'])} | {_max(i['tool_velocity_m_s'])} |"
    )


def _max(stats: dict) -> str:
    return f"{stats['max']:.1e}" if stats.get("ticks") else "-"


_HEAD = (
    "| setting | with a row at its bound: relative error, median / p90 / p99 / max | max "
    "[rad/s] | tool velocity's, max [m/s] | without: relative error, median / p90 / p99 / "
    "max | max [rad/s] | tool velocity's, max [m/s] |"
)


def precision_table(section: dict) -> str:
    """The precision section as Markdown tables: every scenario's ticks pooled, per
    setting; then per scenario and setting, the errors, OSQP's iterations and the cost;
    then the closed loops of each setting (when measured)."""
    if "skipped" in section:
        return f"Precision: skipped ({section['skipped']})."
    about, scenarios = section["about"], section["scenarios"]
    active = sum(s["active_ticks"] for s in scenarios.values())
    ticks = sum(s["ticks"] for s in scenarios.values())
    lines = [
        f"Every tick of {len(scenarios)} closed loops of {about['duration_s']:g} s "
        f"({ticks} ticks, {active} with a row at its bound in the exact solution): the "
        "command's error against the exact solution of the same QP, relative to "
        f"max(|qdot_exact|, {about['floor_rad_s']:g} rad/s), {about['norm']}.",
        "",
        _HEAD,
        "|---|---|---|---|---|---|---|",
    ]
    lines += [_setting_rows(name, s) for name, s in section["pooled"].items()]
    lines += [
        "",
        "Per scenario: the errors as above (median / p99 / max), OSQP's iterations per "
        "tick, the ticks that fell back (OSQP at its max_iter: the command is the safe "
        "fallback, zero velocity, whose relative error is 1), the QP's tick "
        "(`TaskQp.step`: update, OSQP, polish, status) timed on "
        f"{about['timed_ticks']} of its ticks, one call each in turn, {about['passes']} "
        "times (the median over the calls), and "
        "its ratio to the shipped setting's (over the scenarios, the geometric mean: "
        + ", ".join(f"{s} {cost_ratio(section, s):.2f}x" for s in section["pooled"])
        + "):",
        "",
        "| scenario | setting | with a row at its bound | without | iterations, mean "
        "(max) | ticks fallen back | tick median [us] | / shipped |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, sc in scenarios.items():
        for s, f in sc["settings"].items():
            a, i = f["active"]["relative"], f["inactive"]["relative"]
            lines.append(
                f"| {name} | {s} | {_short(a)} | {_short(i)} | {f['mean_iterations']:.1f} "
                f"({f['max_iterations']}) | {f['fallback_ticks']} | "
                f"{f['tick_us']['median']:.1f} | {f['ratio_vs_shipped']:.2f} |"
            )
    lines += [
        "",
        "| scenario | what it holds | ticks | with a row at its bound (exact; OSQP's status; "
        "both) | exact solution's KKT residual, max | without a row: ticks checked, error "
        "/ OSQP's residuals' bound, max |",
        "|---|---|---|---|---|---|",
    ]
    for name, sc in scenarios.items():
        lines.append(
            f"| {name} | {sc['what']} | {sc['ticks']} | {sc['active_ticks']}; "
            f"{sc['flagged_ticks']}; {sc['flagged_and_active_ticks']} | "
            f"{sc['exact_kkt_max']:.1e} | {sc['inactive_ticks_checked']}: "
            f"{sc['inactive_error_over_tolerance_max']:.2f} |"
        )
    if "closed_loop" in section:
        loop = section["closed_loop"]
        lines += [
            "",
            f"The closed loop driven by each setting ({loop['duration_s']:g} s runs):",
            "",
            "| scenario | setting | tracking rms [mm] | tracking max after settling [mm] | "
            "eta0 min | eta2 min | alpha_x at the end [m/rad] | eta3 at the end | mean "
            "iterations |",
            "|---|---|---|---|---|---|---|---|---|",
        ]
        for name, runs in loop["scenarios"].items():
            for s, r in runs.items():
                lines.append(
                    f"| {name} | {s} | {r['tracking_rms_mm']:.4f} | "
                    f"{r['tracking_max_after_settle_mm']:.4f} | {r['eta0_min']:.5f} | "
                    f"{r['eta2_min']:.5f} | {r['alpha_x_final']:.5f} | {r['eta3_final']:.4f} | "
                    f"{r['mean_iterations']:.1f} |"
                )
    return "\n".join(lines)


def _short(stats: dict) -> str:
    if not stats.get("ticks"):
        return "-"
    return " / ".join(f"{stats[k]:.1e}" for k in ("median", "p99", "max"))


def cost_ratio(section: dict, setting: str) -> float:
    """The geometric mean over the scenarios of ``setting``'s tick / the shipped one's."""
    r = [sc["settings"][setting]["ratio_vs_shipped"] for sc in section["scenarios"].values()]
    return float(np.exp(np.mean(np.log(r))))


def precision_sentence(data: dict, page: str) -> str:
    """The sentence of the precision's figures (``data``: a precision.json), linking to
    ``page``."""
    section = data["precision"]
    shipped, polished = section["pooled"]["shipped"], section["pooled"]["polish_active"]
    a, i = shipped["active"], shipped["inactive"]
    ratio = cost_ratio(section, "polish_active")
    scenarios = section["scenarios"].values()
    ticks = sum(sc["ticks"] for sc in scenarios)
    return (
        f"Measured against the exact solution of the same QP at the {ticks} ticks of "
        f"{len(scenarios)} closed loops: on the {i['relative']['ticks']} ticks where no "
        "row is at its bound, the command is within "
        f"{i['absolute_rad_s']['max']:.1e} rad/s of it ({i['relative']['max']:.1e} "
        f"relative, median {i['relative']['median']:.1e}); on the {a['relative']['ticks']} "
        "where one is, "
        f"{a['relative']['median']:.1e} relative in the median, {a['relative']['p90']:.1e} "
        f"at p90 and up to {a['relative']['max']:.1e} ({a['absolute_rad_s']['max']:.1e} "
        "rad/s), nearly all of it in the posture's motion: the tool velocity it makes is "
        f"at most {a['tool_velocity_m_s']['max']:.1e} m/s off. With "
        "`solver.polish_active: true` those ticks' commands are exact to "
        f"{polished['active']['relative']['max']:.1e}, the QP's tick taking {ratio:.2f}x "
        f"the time ([the precision page]({page}))."
    )


def precision_page(data: dict) -> str:
    """docs/explanation/data/precision.md from a precision.json."""
    return "\n".join(
        [
            "# The command's precision",
            "",
            "Generated by `python -m redres.experiments.bench.precision --write` from "
            "[precision.json](precision.json); measured again with `python -m "
            f"redres.experiments.bench.precision --out docs/explanation/data` ("
            f"{wall_time(data['wall_s'])} here; `redres bench` measures the same "
            "section into [bench.json](../../bench.json)). " + measured_sentence(data),
            "",
            "Each scenario is a closed loop as a run makes it (OSQP's commands drive the "
            "arm). At every tick, the QP OSQP was given -- its Hessian, linear term, rows "
            "and bounds, read back from the program -- is solved exactly: daqp, an "
            "active-set solver, finds the active set, and the KKT system of that set is "
            "solved with numpy, its KKT conditions checked (the residual is in the last "
            "table). Each setting is replayed on the same task states, warm-started from "
            "its own previous solution as in a run (the shipped setting's replay gives the "
            "loop's commands to the bit). `polish_active` is `controller.solver."
            "polish_active` (the exact solution on the rows OSQP's solution has at a "
            "bound, its KKT system solved after OSQP); `polishing_on_active_ticks` solves "
            "again with OSQP's polishing on those ticks only; `precise` is the conditions "
            "study's setting (eps 1e-7, polishing, termination checked every iteration).",
            "",
            precision_table(data["precision"]),
            "",
        ]
    )


#: The lines of docs/explanation/method.md between which the precision's sentence sits.
SENTENCE_MARKERS = ("<!-- precision -->", "<!-- /precision -->")
#: Where the committed figures and their page are, under the docs folder.
DATA = Path("explanation") / "data" / "precision.json"
PAGE = Path("explanation") / "data" / "precision.md"
METHOD = Path("explanation") / "method.md"


def method_page(docs: Path) -> str:
    """docs/explanation/method.md with :func:`precision_sentence` of the committed JSON
    between SENTENCE_MARKERS (ValueError without them, once each)."""
    data = json.loads((docs / DATA).read_text())
    page = docs / METHOD
    sentence = precision_sentence(data, "data/precision.md")
    return between_markers(page.read_text(), page, SENTENCE_MARKERS, sentence)


def run_precision(out: Path, quick: bool) -> dict:
    """Measures the section; writes ``out/precision.json`` and ``out/precision.md``."""
    started = time.perf_counter()
    size = QUICK if quick else FULL
    data = {"provenance": provenance(), "quick": quick, "precision": precision_section(size)}
    data["wall_s"] = time.perf_counter() - started
    write_json(out / "precision.json", data)
    if "skipped" not in data["precision"]:
        atomic_write_text(out / "precision.md", precision_page(data))
    return data


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m redres.experiments.bench.precision")
    parser.add_argument("--quick", action="store_true", help="5 s runs, fewer ticks timed")
    parser.add_argument("--out", type=Path, default=Path("results/precision"))
    parser.add_argument(
        "--write", action="store_true",
        help="write DOCS' precision page and method.md's sentence from the committed JSON",
    )  # fmt: skip
    parser.add_argument("--docs", type=Path, default=Path("docs"))
    args = parser.parse_args(argv)
    if args.write:
        try:
            data = json.loads((args.docs / DATA).read_text())
            page, method = precision_page(data), method_page(args.docs)
        except (OSError, KeyError, ValueError) as e:
            print(f"error: {e}", file=sys.stderr)
            return 2
        atomic_write_text(args.docs / PAGE, page)
        atomic_write_text(args.docs / METHOD, method)
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    data = run_precision(args.out, args.quick)
    if "skipped" in data["precision"]:
        print(f"skipped: {data['precision']['skipped']}", file=sys.stderr)
        return 1
    print(precision_sentence(data, str(args.out / "precision.md")))
    return 0


if __name__ == "__main__":
    sys.exit(main())
