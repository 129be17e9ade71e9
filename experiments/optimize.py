"""``redres optimize``: the static experiments of the paper's Figs. 4 and 5.

Notation: W world, T tool tip, C the contact frame at the curve's start (x_C its
tangent, z_C the plate normal). Positions [m], angles [rad].

From the initial configuration the tool tip is held where it is (a hard equality row,
``J_t qdot = -k (p_WT - p_WT(0))``) while repeated QP steps climb one measure::

    minimise  -(g / |g|)^T qdot + |qdot|^2      g the measure's gradient at q
    s.t.      J_t qdot = -k (p_WT - p_WT(0)),   joint position and velocity limits
    then      q <- q + h qdot                  (h halved when the step does not improve)

until the measure stops improving (the step h has shrunk below ``min_step_size``) or
``max_iterations``. The gradient is either the analytic one
(``systems.measures``) or, as in the paper's comparison, forward differences of the
measure with a fixed joint step ``step`` [rad].

Measures: ``eta0`` (manipulability), ``alpha_x`` and ``alpha_z`` (translational velocity
transmission ratios along x_C and z_C [m/rad]), ``beta_z`` (rotational, about z_C); taken
at ``controller.measure_point`` (the tool tip by default, ``systems.measure_point``).

The paper's "numerical method with a fixed step size delta theta = 0.01" has more than one
reading; ``--numeric-method`` chooses (``NUMERIC_METHODS``):

  * ``climb`` -- the climb above with the forward-difference gradient (step 0.01 rad);
  * ``fixed_step`` -- steps of fixed length ``step`` [rad] along the normalised
    forward-difference gradient, projected by the same QP so that the tool is held,
    until a step no longer improves the measure (no backtracking);
  * ``coordinate`` -- gradient-free: from the 2n postures with one joint changed by
    +-``step`` [rad] and the tool re-projected onto its start (Gauss-Newton on the other
    joints), the best one if it improves the measure; stop when none does.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from redres.diagrams.arm import arm_kinematics, start_posture
from redres.diagrams.config import Config, config_from_data, config_to_dict
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.reference import resolve_reference
from redres.experiments.outputs import write_json
from redres.experiments.pictures import draw_pictures, with_pictures_missing
from redres.experiments.plots import save_figure
from redres.systems import measures as m
from redres.systems.kinematics import ArmKinematics
from redres.systems.measure_point import resolve_measure_point
from redres.systems.qp_terms import GradientCost, JointLimitRows, StackedQp, TrackingRows
from redres.systems.task_state import ContactReference, TaskState

__all__ = [
    "INTERRUPTED",
    "MEASURES",
    "NUMERIC_METHODS",
    "OptimizeResult",
    "climb",
    "coordinate_search",
    "fixed_step_climb",
    "measure_values",
    "optimize_pictures",
    "run_optimize",
]

MEASURES = ("eta0", "alpha_x", "alpha_z", "beta_z")
GRADIENTS = ("analytic", "numeric")
#: The readings of the paper's numeric method (``--numeric-method``).
NUMERIC_METHODS = ("climb", "fixed_step", "coordinate")
#: ``stopped_because`` of a climb stopped by Ctrl-C (its optimize.json: "complete": false).
INTERRUPTED = "interrupted"


#: Which field of ``TaskMeasures`` each measure is, and along which pair of directions
#: (alpha_z is the translational ratio along z_C: the "alpha_x" of the pair (z_C, z_C)).
_FIELDS = {
    "eta0": ("eta0", False),
    "alpha_x": ("alpha_x", False),
    "alpha_z": ("alpha_x", True),
    "beta_z": ("beta_z", False),
}


def _task_measures(
    kin: ArmKinematics, q: np.ndarray, x_C, z_C, along_z: bool, gradients: bool, point=None
):
    """The tick's measures at q (``measures.evaluate_task_measures``, the compiled path
    with its SVD fallback), for the directions (x_C, z_C), or (z_C, z_C); J taken at
    ``point`` (a ``measure_point.MeasurePoint``; None: the tool tip)."""
    r = kin.evaluate(q)
    u = z_C if along_z else x_C
    if point is None:
        J, H = r.J, r.H
    else:
        _, J, H = point.evaluate(kin.chain, q)
    return m.evaluate_task_measures(J, H, u, z_C, r.R_WT[:, 2], gradients)


def measure_values(kin: ArmKinematics, q: np.ndarray, x_C, z_C, point=None) -> dict[str, float]:
    """The four measures at q."""
    tm = _task_measures(kin, q, x_C, z_C, False, False, point)
    tz = _task_measures(kin, q, x_C, z_C, True, False, point)
    return {"eta0": tm.eta0, "alpha_x": tm.alpha_x, "alpha_z": tz.alpha_x, "beta_z": tm.beta_z}


def _value(kin: ArmKinematics, q: np.ndarray, name: str, x_C, z_C, point=None) -> float:
    name_, along_z = _FIELDS[name]
    return getattr(_task_measures(kin, q, x_C, z_C, along_z, False, point), name_)


def analytic_gradient(
    kin: ArmKinematics, q: np.ndarray, name: str, x_C, z_C, point=None
) -> np.ndarray:
    name_, along_z = _FIELDS[name]
    return getattr(_task_measures(kin, q, x_C, z_C, along_z, True, point), f"{name_}_gradient")


def numeric_gradient(
    kin: ArmKinematics, q: np.ndarray, name: str, x_C, z_C, step: float, point=None
) -> np.ndarray:
    """Forward differences ``(f(q + h e_i) - f(q)) / h`` with a fixed step h [rad]."""
    f0 = _value(kin, q, name, x_C, z_C, point)
    g = np.empty(q.size)
    for i in range(q.size):
        dq = q.copy()
        dq[i] += step
        g[i] = (_value(kin, dq, name, x_C, z_C, point) - f0) / step
    return g


@dataclass
class OptimizeResult:
    measure: str
    gradient: str
    step: float
    initial_positions: np.ndarray
    final_positions: np.ndarray
    initial: dict[str, float]
    final: dict[str, float]
    iterations: int
    tool_displacement_m: float
    stopped_because: str
    history: list[float] = field(default_factory=list)
    numeric_method: str = "climb"
    measure_point: str = "tool"

    @property
    def complete(self) -> bool:
        """False when Ctrl-C stopped the climb (``stopped_because`` "interrupted")."""
        return self.stopped_because != INTERRUPTED

    def to_json(self) -> dict:
        return {
            "measure": self.measure,
            "gradient": self.gradient,
            "step_rad": self.step,
            "numeric_method": self.numeric_method,
            "measure_point": self.measure_point,
            "initial": self.initial,
            "final": self.final,
            "improvement": self.final[self.measure] - self.initial[self.measure],
            "iterations": self.iterations,
            "stopped_because": self.stopped_because,
            "complete": self.complete,
            "tool_displacement_m": self.tool_displacement_m,
            "initial_positions": [float(x) for x in self.initial_positions],
            "final_positions": [float(x) for x in self.final_positions],
            "history": self.history,
        }


@dataclass
class _Path:
    """Where a climb has been: the values it accepted, the tool tip's largest drift from
    its start [m], why it stopped, its steps."""

    history: list[float]
    displacement: float = 0.0
    stopped: str = "max_iterations"
    iterations: int = 0

    def accept(self, kin: ArmKinematics, q: np.ndarray, value: float, p0: np.ndarray) -> None:
        """The climb moved to ``q``, where the measure is ``value``."""
        self.history.append(value)
        drift = float(np.linalg.norm(kin.evaluate(q).p_WT - p0))
        self.displacement = max(self.displacement, drift)


def _hold_program(
    kin: ArmKinematics, position_limit_margin: float
) -> tuple[StackedQp, TrackingRows, GradientCost]:
    """The climbs' QP: a step up the measure's normalised gradient (``GradientCost``,
    its gradient set each step) with the tool tip held (hard ``TrackingRows``, its gain
    set each step) within the joint limits less ``position_limit_margin`` [rad]; Drake's
    default OSQP options, each step solved from zero (as the climbs always were)."""
    ascent = GradientCost()
    hold = TrackingRows(gain=1.0, slack_weight=None, feedforward=False)
    limits = JointLimitRows(
        kin.position_lower_limits,
        kin.position_upper_limits,
        kin.velocity_limits,
        position_limit_margin,
    )
    return StackedQp(kin.num_joints, [hold, limits], 1.0, [ascent]), hold, ascent


def climb(
    kin: ArmKinematics,
    q0: np.ndarray,
    x_C: np.ndarray,
    z_C: np.ndarray,
    measure: str,
    gradient: str = "analytic",
    step: float = 0.01,
    initial_step_size: float = 0.02,
    min_step_size: float = 1e-7,
    hold_gain: float = 0.5,
    max_iterations: int = 50000,
    position_limit_margin: float = 0.02,
    point=None,
    stop: Callable[[int, float], bool] | None = None,
) -> OptimizeResult:
    """Climbs ``measure`` from ``q0`` [rad] with the tool tip held (see the module doc).

    Each step solves the QP with the gradient g normalised (the unconstrained step is
    ``h g / (2 |g|)``, about h/2 rad) and moves ``q += h qdot``. A step that does not
    increase the measure is undone and h halved; an accepted one grows h by 1.5 (up to
    ``initial_step_size``). The climb stops when h falls below ``min_step_size``: no
    step along the (analytic or finite-difference) gradient improves the measure any
    more. ``hold_gain`` is the fraction of the tool's drift corrected per step.
    ``stop(path.iterations, value)``, called before each step, ends the climb where it is
    when it returns True (``stopped_because`` "interrupted": Ctrl-C).
    """
    _check(measure, step)
    if gradient not in GRADIENTS:
        raise ValueError(f"gradient = {gradient!r}: must be 'analytic' or 'numeric'")
    program, hold, ascent = _hold_program(kin, position_limit_margin)

    def grad(q):
        if gradient == "analytic":
            return analytic_gradient(kin, q, measure, x_C, z_C, point)
        return numeric_gradient(kin, q, measure, x_C, z_C, step, point)

    q = np.asarray(q0, dtype=float).copy()
    p0 = kin.evaluate(q).p_WT.copy()
    value = _value(kin, q, measure, x_C, z_C, point)
    path = _Path([value])
    h = initial_step_size
    while path.iterations < max_iterations:
        if stop is not None and stop(path.iterations, value):
            path.stopped = INTERRUPTED
            break
        path.iterations += 1
        if h < min_step_size:
            path.stopped = "no_improvement"
            break
        g = grad(q)
        norm = float(np.linalg.norm(g))
        if norm == 0.0:
            path.stopped = "zero_gradient"
            break
        # The hold row asks the tool back by hold_gain of its drift within this step.
        hold.gain = hold_gain / h
        ascent.gradient = g / norm
        state = TaskState(kin.evaluate(q), None, ContactReference(p0, np.zeros(3), np.eye(3)))
        program.update(state, h)
        solution = program.solve()
        if not solution.success:
            path.stopped = "solver_failure"
            break
        q_new = q + h * solution.x[: kin.num_joints]
        new = _value(kin, q_new, measure, x_C, z_C, point)
        if new > value:
            q, value = q_new, new
            path.accept(kin, q, value, p0)
            h = min(1.5 * h, initial_step_size)
        else:
            h *= 0.5
    return _result(kin, q0, q, x_C, z_C, measure, gradient, step, path, "climb", point)


def _result(kin, q0, q, x_C, z_C, measure, gradient, step, path: _Path, method, point):
    """The climb's ``OptimizeResult`` (``method``: the reading of the numeric gradient)."""
    every = max(1, len(path.history) // 500)
    q0 = np.asarray(q0, dtype=float)
    return OptimizeResult(
        measure=measure,
        gradient=gradient,
        step=step,
        initial_positions=q0,
        final_positions=q,
        initial=measure_values(kin, q0, x_C, z_C, point),
        final=measure_values(kin, q, x_C, z_C, point),
        iterations=path.iterations,
        tool_displacement_m=path.displacement,
        stopped_because=path.stopped,
        history=[float(v) for v in path.history[::every]],
        numeric_method=method if gradient == "numeric" else "climb",
        measure_point="tool" if point is None else point.name,
    )


def _check(measure: str, step: float) -> None:
    if measure not in MEASURES:
        raise ValueError(f"measure = {measure!r}: must be one of {', '.join(MEASURES)}")
    if not step > 0:
        raise ValueError(f"step = {step}: must be > 0")


def fixed_step_climb(
    kin: ArmKinematics,
    q0: np.ndarray,
    x_C: np.ndarray,
    z_C: np.ndarray,
    measure: str,
    step: float = 0.01,
    max_iterations: int = 50000,
    position_limit_margin: float = 0.02,
    point=None,
    stop: Callable[[int, float], bool] | None = None,
) -> OptimizeResult:
    """The reading "fixed step": each step has length ``step`` [rad], along the
    normalised forward-difference gradient (difference step ``step`` too) as the QP of
    ``climb`` projects it onto the motions that hold the tool (``J_t qdot = 0``, the
    joint limits); then the tool's second-order drift is taken back by Gauss-Newton on
    every joint (``_reproject``, a change of O(step^2)). The climb stops at the first step
    that does not improve the measure (that step is not taken), or when ``stop`` says
    so (as in ``climb``)."""
    _check(measure, step)
    program, _, ascent = _hold_program(kin, position_limit_margin)
    q = np.asarray(q0, dtype=float).copy()
    p0 = kin.evaluate(q).p_WT.copy()
    value = _value(kin, q, measure, x_C, z_C, point)
    path = _Path([value])
    while path.iterations < max_iterations:
        if stop is not None and stop(path.iterations, value):
            path.stopped = INTERRUPTED
            break
        path.iterations += 1
        g = numeric_gradient(kin, q, measure, x_C, z_C, step, point)
        norm = float(np.linalg.norm(g))
        if norm == 0.0:
            path.stopped = "zero_gradient"
            break
        ascent.gradient = g / norm
        r = kin.evaluate(q)
        # The hold row's right-hand side -gain (p_WT - p_WC) is zero with p_WC = p_WT.
        state = TaskState(r, None, ContactReference(r.p_WT, np.zeros(3), np.eye(3)))
        program.update(state, step)
        solution = program.solve()
        if not solution.success:
            path.stopped = "solver_failure"
            break
        qdot = solution.x[: kin.num_joints]
        length = float(np.linalg.norm(qdot))
        if length == 0.0:
            path.stopped = "zero_gradient"
            break
        q_new = _reproject(kin, q + (step / length) * qdot, p0, None)  # length `step` [rad]
        if q_new is None:
            path.stopped = "solver_failure"
            break
        new = _value(kin, q_new, measure, x_C, z_C, point)
        if not new > value:
            path.stopped = "no_improvement"
            break
        q, value = q_new, new
        path.accept(kin, q, value, p0)
    return _result(kin, q0, q, x_C, z_C, measure, "numeric", step, path, "fixed_step", point)


def _reproject(
    kin: ArmKinematics,
    q: np.ndarray,
    p0: np.ndarray,
    held: int | None,
    tolerance: float = 1e-10,
    iterations: int = 8,
) -> np.ndarray | None:
    """q with the tool tip moved back onto p0 [m] by (least-norm) Gauss-Newton steps on
    every joint but ``held`` (None: every joint); None when it does not get within
    ``tolerance`` [m]."""
    q = q.copy()
    free = np.arange(q.size) != (-1 if held is None else held)
    for _ in range(iterations):
        r = kin.evaluate(q)
        e = r.p_WT - p0
        if float(np.linalg.norm(e)) <= tolerance:
            return q
        dq, *_ = np.linalg.lstsq(r.J_t[:, free], -e, rcond=None)
        q[free] += dq
    return q if float(np.linalg.norm(kin.evaluate(q).p_WT - p0)) <= tolerance else None


def coordinate_search(
    kin: ArmKinematics,
    q0: np.ndarray,
    x_C: np.ndarray,
    z_C: np.ndarray,
    measure: str,
    step: float = 0.01,
    max_iterations: int = 50000,
    position_limit_margin: float = 0.02,
    point=None,
    stop: Callable[[int, float], bool] | None = None,
) -> OptimizeResult:
    """The gradient-free reading: each iteration tries every joint at +-``step`` [rad],
    the tool tip re-projected onto its start by the other joints (``_reproject``), within
    the position limits less the margin; it moves to the best candidate if that improves
    the measure and stops when none does, or when ``stop`` says so (as in ``climb``)."""
    _check(measure, step)
    lower = kin.position_lower_limits + position_limit_margin
    upper = kin.position_upper_limits - position_limit_margin
    q = np.asarray(q0, dtype=float).copy()
    p0 = kin.evaluate(q).p_WT.copy()
    value = _value(kin, q, measure, x_C, z_C, point)
    path = _Path([value])
    while path.iterations < max_iterations:
        if stop is not None and stop(path.iterations, value):
            path.stopped = INTERRUPTED
            break
        path.iterations += 1
        best, best_q = value, None
        for i in range(q.size):
            for sign in (1.0, -1.0):
                candidate = q.copy()
                candidate[i] += sign * step
                candidate = _reproject(kin, candidate, p0, i)
                if candidate is None or np.any(candidate < lower) or np.any(candidate > upper):
                    continue
                v = _value(kin, candidate, measure, x_C, z_C, point)
                if v > best:
                    best, best_q = v, candidate
        if best_q is None:
            path.stopped = "no_improvement"
            break
        q, value = best_q, best
        path.accept(kin, q, value, p0)
    return _result(kin, q0, q, x_C, z_C, measure, "numeric", step, path, "coordinate", point)


def task_directions(config: Config) -> tuple[np.ndarray, np.ndarray]:
    """x_C and z_C of the contact frame at the curve's start."""
    reference = resolve_reference(config).point(0.0)  # the Lissajous curve's or the path's
    return reference.x_C.copy(), reference.z_C.copy()


def run_optimize(
    config: Config,
    measure: str,
    gradient: str,
    step: float,
    out: Path,
    numeric_method: str = "climb",
    progress: Callable[[int, float], None] | None = None,
    pictures: bool = True,
    **kw,
) -> OptimizeResult:
    """Climbs from the config's initial positions, the measures at the config's
    ``controller.measure_point``; ``numeric_method`` (``NUMERIC_METHODS``) chooses the
    reading of ``gradient = "numeric"``. Writes optimize.json (with the configuration,
    and a ``pictures`` block: ``experiments.pictures``), then posture.png (not with
    ``pictures`` False: the block lists it missing, ``redres plots`` draws it).

    ``progress(iterations, value)`` is called before each step. A stop signal (Ctrl-C;
    SIGTERM, SIGHUP from the command line; in the main thread) stops the climb where it
    is: optimize.json is written with ``"stopped_because": "interrupted"`` and
    ``"complete": false``, posture.png is not drawn (so that the command returns at
    once). One while posture.png is drawn leaves it missing, the climb complete."""
    if numeric_method not in NUMERIC_METHODS:
        raise ValueError(
            f"numeric_method = {numeric_method!r}: must be one of {', '.join(NUMERIC_METHODS)}"
        )
    kin = arm_kinematics(config)
    q0 = start_posture(config, kin)
    x_C, z_C = task_directions(config)
    point = resolve_measure_point(kin, config.controller.measure_point)
    # Before the climb, not after: a climb stopped by Ctrl-C writes its optimize.json at
    # once (this takes tens of milliseconds).
    config_data = config_to_dict(config)
    with StopOnInterrupt() as interrupt:

        def stop(iterations: int, value: float) -> bool:
            if progress is not None:
                progress(iterations, value)
            return interrupt.requested

        kw = {"point": point, "stop": stop, **kw}
        if gradient == "numeric" and numeric_method == "fixed_step":
            result = fixed_step_climb(kin, q0, x_C, z_C, measure, step, **kw)
        elif gradient == "numeric" and numeric_method == "coordinate":
            result = coordinate_search(kin, q0, x_C, z_C, measure, step, **kw)
        else:
            result = climb(kin, q0, x_C, z_C, measure, gradient, step, **kw)
        data = result.to_json() | {"config": config_data}
        data = with_pictures_missing(data, out, ["posture.png"])
        write_json(out / "optimize.json", data)
    if pictures and result.complete and not interrupt.requested:
        draw_pictures(out / "optimize.json", data, optimize_pictures(out, data), out)
    return result


def optimize_pictures(out: Path, data: dict) -> dict:
    """posture.png of the climb whose optimize.json (``data``, with its configuration)
    is in ``out``."""
    config = config_from_data(data["config"], str(out / "optimize.json"))
    return {"posture.png": lambda: plot_postures(arm_kinematics(config), data, out / "posture.png")}


# --------------------------------------------------------------------- picture
def _chain_points(kin: ArmKinematics, q: np.ndarray) -> np.ndarray:
    """Joint origins and the tool tip [m] in W, base to tip (for a stick drawing)."""
    plant = kin.plant
    context = plant.CreateDefaultContext()
    q_full = plant.GetPositions(context)
    q_full[kin.position_indices] = q
    plant.SetPositions(context, q_full)
    points = [joint.frame_on_child().CalcPoseInWorld(context).translation() for joint in kin.joints]
    points.append(kin.evaluate(q).p_WT)
    return np.array(points)


def plot_postures(kin: ArmKinematics, result: dict, path: Path) -> Path:
    """The initial (grey) and final (coloured) postures of a climb (``result``: its
    optimize.json), seen from two sides."""
    import matplotlib.pyplot as plt

    a = _chain_points(kin, np.asarray(result["initial_positions"]))
    b = _chain_points(kin, np.asarray(result["final_positions"]))
    fig = plt.figure(figsize=(10, 5))
    for k, (elev, azim) in enumerate(((20, -60), (89, -90))):
        ax = fig.add_subplot(1, 2, k + 1, projection="3d")
        ax.plot(*a.T, "-o", color="0.6", lw=3, ms=4, label="initial")
        ax.plot(*b.T, "-o", color="tab:blue", lw=3, ms=4, label="final")
        ax.scatter(*b[-1], color="tab:red", s=30, label="tool tip")
        ax.plot([0], [0], [0], "ks", label="base (W)")
        ax.set_xlabel("x_W [m]")
        ax.set_ylabel("y_W [m]")
        ax.set_zlabel("z_W [m]")
        ax.view_init(elev=elev, azim=azim)
        pts = np.vstack((a, b, np.zeros((1, 3))))
        mid = pts.mean(axis=0)
        half = 0.55 * max(np.ptp(pts, axis=0).max(), 0.3)
        ax.set_xlim(mid[0] - half, mid[0] + half)
        ax.set_ylim(mid[1] - half, mid[1] + half)
        ax.set_zlim(mid[2] - half, mid[2] + half)
        if k == 0:
            ax.legend(fontsize=8, loc="upper left")
    name = result["measure"]
    fig.suptitle(
        f"max {name} ({result['gradient']} gradient): {result['initial'][name]:.4g} -> "
        f"{result['final'][name]:.4g}, tool held within "
        f"{1e3 * result['tool_displacement_m']:.3f} mm"
    )
    fig.tight_layout()
    return save_figure(fig, path)
