"""What the controller tracks: the paper's point on a plate, a pose, a point.

Notation (Drake monogram, SI units): W world, T the tool frame (its tip), C the task frame
of one tick (origin ``p_WC``, moving at ``v_WC``; ``x_C`` the direction of the
translational ratios alpha_x and gamma_x, ``z_C`` the axis of the rotational ratios beta_z
and gamma_z and of the orientation cone), ``Td`` the desired pose of T. Positions [m],
angles [rad], velocities [m/s] and [rad/s].

A task is two things:

* **The task frame of each tick.** A task declares its inputs on the measure evaluator
  (:meth:`Task.declare_inputs`) and turns them, each tick, into the 15-vector every
  measure is evaluated against -- ``[p_WC, v_WC, x_C, y_C, z_C]``, the
  ``ContactReference`` of ``systems.task_state``, the vector the compiled
  ``_fast_kernels.task_state_into`` takes (it reads ``x_C`` and ``z_C`` for the ratios
  and the cone, the tracking rows read ``p_WC`` and ``v_WC``) -- and, when its rows need
  more, a ``target`` of its own (the pose task's desired orientation and angular
  velocity). So the singular-region bound, the cone and the ratios, written once against
  that frame, serve every task, on the same compiled path.
* **Its tracking rows** (:meth:`Task.rows`): the recipe's ``TaskTracking`` entry stands
  for them (``systems.ingredients``), and, when its rows push harder than the paper's
  against the singular-region bound, the bound's slack weight of its default recipe
  (:attr:`Task.singular_region_slack_weight`, ``ingredients.task_recipe``).

``PlateTask`` is the paper's: the contact frame C of a ``reference`` input (a point of a
curve on a plate, x_C its tangent, z_C the plate normal), ``J_t qdot + nu1 = -k1 (p_WT -
p_WC) [+ v_WC]``. ``PoseTask`` tracks a pose ``X_WTd`` with its velocity ``V_WTd`` fed
forward: three position rows and three orientation rows, each block slacked with its own
weight. ``PointTask`` tracks a point only.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import Context, LeafSystem

from redres.systems import _fast_kernels
from redres.systems.checks import check_choice, check_nonnegative, check_positive, check_vector
from redres.systems.qp_terms import ConstraintRows, TrackingRows
from redres.systems.task_state import REFERENCE_SIZE, ContactReference, TaskState

__all__ = [
    "PlateTask",
    "PointTask",
    "PoseOrientationRows",
    "PosePositionRows",
    "PoseTarget",
    "PoseTask",
    "Task",
    "TaskReader",
]

#: What a task's reader returns each tick: the task frame and the task's own target.
TaskReader = Callable[[Context], tuple[ContactReference, object | None]]

_AXES = ("x", "y", "z")


class Task:
    """The protocol of a task (see the module docstring).

    Attributes:
      inputs: the names of the input ports the task declares on the evaluator (and the
        controller exports under the same names), in order.
    """

    inputs: tuple[str, ...] = ()

    @property
    def singular_region_slack_weight(self) -> float | None:
        """[s^2] The singular-region bound's slack weight of the recipe a controller on
        this task is built with when it is given none (``ingredients.task_recipe``);
        None: the controller section's ``w0``."""
        return None

    def declare_inputs(self, system: LeafSystem) -> TaskReader:
        """Declares the task's input ports on ``system`` and returns the function that
        reads them each tick: ``reader(context) -> (ContactReference, target)``. A
        reference with a non-finite entry makes the tick's state invalid (the controller
        then falls back safely)."""
        raise NotImplementedError

    def rows(self, controller) -> list[ConstraintRows]:
        """The task's tracking rows, as a recipe's ``TaskTracking`` entry adds them;
        ``controller``: the ``ControllerConfig`` the controller is built with (for
        the settings a task takes from it)."""
        raise NotImplementedError

    def validate(self) -> None:
        """Raises ValueError naming the first setting out of range."""


class _ConfiguredTask(Task):
    """A task of ours: its settings in its nested ``Config`` dataclass, checked when the
    task is made; the singular-region slack weight its config's, where it has one."""

    Config: type

    def __init__(self, config=None) -> None:
        self.config = type(self).Config() if config is None else config
        self.validate()

    def validate(self) -> None:
        self.config.validate()

    @property
    def singular_region_slack_weight(self) -> float | None:
        return getattr(self.config, "singular_region_slack_weight", None)


# ------------------------------------------------------------------- the plate
class PlateTask(_ConfiguredTask):
    """The paper's task: the tool tip on a curve drawn on a plate, z_T in a cone about the
    plate normal, the ratios along the curve's tangent (alpha_x) and about the normal
    (beta_z).

    Input ``reference``: the contact frame C (15, ``ContactReference.to_vector``,
    ``task_state.REFERENCE_NAMES``: p_WC [m], v_WC [m/s], R_WC's columns x_C, y_C, z_C),
    e.g. ``AddLissajousReference``'s output; read by name with ``ReferenceView``. Rows:
    ``J_t qdot + nu1 = -k1 (p_WT - p_WC) [+ v_WC]`` (``qp_terms.TrackingRows``).
    """

    inputs = ("reference",)

    @dataclass
    class Config:
        """The tracking rows' settings; None takes the controller's value (so that a run's
        ``controller`` section, ``k1``, ``w1``, ``feedforward``, sets them)."""

        gain: float | None = None  # [1/s] k1
        slack_weight: float | None = None  # [s^2/m^2] w1
        feedforward: bool | None = None  # add v_WC to the rows

        def validate(self, prefix: str = "PlateTask.Config") -> None:
            if self.gain is not None:
                check_nonnegative(self.gain, f"{prefix}.gain")
            if self.slack_weight is not None:
                check_positive(self.slack_weight, f"{prefix}.slack_weight")
            if self.feedforward is not None and not isinstance(self.feedforward, bool):
                raise ValueError(
                    f"{prefix}.feedforward = {self.feedforward!r}: must be True, False or None"
                )

    def __init__(self, config: PlateTask.Config | None = None) -> None:
        super().__init__(config)

    def declare_inputs(self, system: LeafSystem) -> TaskReader:
        port = system.DeclareVectorInputPort("reference", REFERENCE_SIZE)

        def read(context: Context):
            # Eval gives a new array of the port's size: the reference may hold it uncopied.
            return ContactReference.of_port_value(port.Eval(context)), None

        return read

    def rows(self, controller) -> list[ConstraintRows]:
        c = self.config
        gain = controller.k1 if c.gain is None else c.gain
        weight = controller.w1 if c.slack_weight is None else c.slack_weight
        feedforward = controller.feedforward if c.feedforward is None else c.feedforward
        return [TrackingRows(gain, weight, feedforward)]


# ------------------------------------------------------------------- the pose
@dataclass(frozen=True, slots=True)
class PoseTarget:
    """The pose task's ``target`` of one tick: the desired orientation ``R_WTd`` (3, 3)
    and angular velocity ``w_WTd`` [rad/s] (3,), in W."""

    R_WTd: np.ndarray
    w_WTd: np.ndarray


def _unit(v: np.ndarray) -> np.ndarray | None:
    norm = math.sqrt(float(v @ v))
    return v / norm if norm > 0.0 and math.isfinite(norm) else None


def _task_frame(p, v, x, z, out: np.ndarray) -> None:
    """``[p, v, x, y, z]`` into ``out`` (15,), y = z x x made unit (or any unit vector
    normal to z when x is along z: y is read by no measure)."""
    out[0:3] = p
    out[3:6] = v
    out[6:9] = x
    out[12:15] = z
    # z x x on Python floats: this runs every tick, and numpy's cross of two 3-vectors
    # costs more than the pose task's rows.
    zx, zy, zz = out[12:15].tolist()
    xx, xy, xz = out[6:9].tolist()
    y0, y1, y2 = zy * xz - zz * xy, zz * xx - zx * xz, zx * xy - zy * xx
    norm = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if norm > 0.0 and math.isfinite(norm):
        out[9:12] = (y0 / norm, y1 / norm, y2 / norm)
        return
    y = _unit(np.cross(z, (1.0, 0.0, 0.0)))
    y = _unit(np.cross(z, (0.0, 1.0, 0.0))) if y is None else y
    out[9:12] = y if y is not None else (0.0, 0.0, 0.0)


class PosePositionRows(ConstraintRows):
    """The tool tip at the desired position, the desired velocity fed forward:
    ``J_t qdot + nu_p = v_WTd + clip(k_p (p_WTd - p_WT), v_max)`` (3 rows, one slack
    weight; ``_fast_kernels.pose_position_rows``). ``v_max`` [m/s] bounds what the error
    may ask for, so that a target out of reach asks for a bounded velocity."""

    size = 3
    equality = True
    slack_status = "nu1_norm"

    def __init__(self, gain: float, slack_weight: float, max_speed: float = math.inf) -> None:
        self.gain = gain  # [1/s]
        self.slack_weight = slack_weight
        self.max_speed = max_speed  # [m/s]

    def fill(self, state: TaskState, dt, A, lower, upper) -> None:
        kin = state.kinematics
        _fast_kernels.pose_position_rows(
            kin.J, kin.p_WT, state.reference.vector, self.gain, self.max_speed, A, lower,
            upper, 0,
        )  # fmt: skip


class PoseOrientationRows(ConstraintRows):
    """T's orientation at the desired one, the desired angular velocity fed forward:
    ``J_w qdot + nu_R = w_WTd + clip(k_R theta a, w_max)``, theta a the rotation vector
    (in W) of ``R_WTd R_WT^T`` (3 rows, one slack weight;
    ``_fast_kernels.pose_orientation_rows``). Reads ``state.target`` (a
    ``PoseTarget``)."""

    size = 3
    equality = True

    def __init__(self, gain: float, slack_weight: float, max_rate: float = math.inf) -> None:
        self.gain = gain  # [1/s]
        self.slack_weight = slack_weight
        self.max_rate = max_rate  # [rad/s]

    def fill(self, state: TaskState, dt, A, lower, upper) -> None:
        kin = state.kinematics
        target: PoseTarget = state.target
        _fast_kernels.pose_orientation_rows(
            kin.J, kin.R_WT, target.R_WTd, target.w_WTd, self.gain, self.max_rate, A,
            lower, upper, 0,
        )  # fmt: skip


def _check_axis(value, name: str) -> None:
    check_vector(value, 3, name)
    if not np.linalg.norm(value) > 0:
        raise ValueError(f"{name} = {list(value)}: must not be zero")


class PoseTask(_ConfiguredTask):
    """The tool frame T at a desired pose ``X_WTd``, moving at ``V_WTd``, as Drake's
    differential IK is driven (e.g. by a ``PiecewisePose`` trajectory and its
    derivative).

    Inputs ``desired_pose`` (an abstract ``RigidTransform``, X_WTd) and
    ``desired_velocity`` (an abstract ``SpatialVelocity``, V_WTd in W; zero when
    unconnected). Rows: three position rows (``PosePositionRows``) and three orientation
    rows (``PoseOrientationRows``), each block with its own gain and slack weight, the
    velocity fed forward and the error corrected, the correction's norm clipped.

    The task frame (what the singular-region bound, the cone and the ratios see): p_WC =
    p_WTd, v_WC = v_WTd; z_C = the desired z_T (the cone keeps z_T about it; beta_z and
    gamma_z are about it); x_C, the direction of alpha_x and gamma_x, by
    ``alpha_direction``: ``"velocity"`` (default) the desired linear velocity's direction,
    falling back to the desired T's ``alpha_fallback_axis`` while the speed is below
    ``velocity_floor``, or one of T's axes ``"x"``, ``"y"``, ``"z"`` (of the desired T).
    To put the cone and beta about another axis of your tool, choose ``X_FT`` so that
    T's z is that axis.
    """

    inputs = ("desired_pose", "desired_velocity")

    @dataclass
    class Config:
        """The pose rows and the ratios' directions."""

        # [1/s] the position error's time constant: 50 ms (10 control ticks at 200 Hz)
        position_gain: float = 20.0
        # [s^2/m^2] the position rows' slack weight. Lower than the plate task's w1 (1e7)
        # and far below the singular-region bound's (singular_region_slack_weight), so
        # that the bound wins when a target leaves the reach, while a reachable target is
        # still tracked to a fraction of a millimetre.
        position_slack_weight: float = 3e5
        # [m/s] the most the position error may ask for, beyond the fed-forward velocity
        # (a target out of reach asks for a bounded velocity)
        max_position_correction: float = 0.1
        orientation_gain: float = 20.0  # [1/s]
        orientation_slack_weight: float = 3e4  # [s^2/rad^2] below the position's
        max_orientation_correction: float = 0.5  # [rad/s]
        # [s^2] the singular-region bound's slack weight (w0) in the recipe a controller
        # on this task gets when it is given none; None: the controller section's w0.
        # Past the reach the position rows keep asking for the desired velocity plus the
        # clipped correction, and the bound gives against that push in inverse
        # proportion to its weight: the paper's w0, set against the plate task's
        # tracking, lets eta0 sink further below b0 than a pose task promises; at this
        # weight what is left is the solver's tolerance (eps_abs / k0). The collision
        # rows' weight is raised alike, so that they stay above the bound
        # (ingredients.task_recipe). The figures of every case tried, at both weights:
        # docs/howto/from_diffik.md.
        singular_region_slack_weight: float | None = 1e10
        # "velocity", "x", "y" or "z": x_C along the desired velocity, or T's axis
        alpha_direction: str = "velocity"
        alpha_fallback_axis: str = "x"  # T's axis x_C takes while the speed is low
        velocity_floor: float = 1e-4  # [m/s] below it, x_C is alpha_fallback_axis

        def validate(self, prefix: str = "PoseTask.Config") -> None:
            for name in ("position_gain", "orientation_gain", "velocity_floor"):
                check_nonnegative(getattr(self, name), f"{prefix}.{name}")
            for name in ("position_slack_weight", "orientation_slack_weight"):
                check_positive(getattr(self, name), f"{prefix}.{name}")
            for name in ("max_position_correction", "max_orientation_correction"):
                value = getattr(self, name)
                if not value > 0:  # inf allowed: no clip
                    raise ValueError(f"{prefix}.{name} = {value}: must be > 0 (inf: no clip)")
            check_choice(self.alpha_direction, f"{prefix}.alpha_direction", ("velocity", *_AXES))
            check_choice(self.alpha_fallback_axis, f"{prefix}.alpha_fallback_axis", _AXES)
            weight = self.singular_region_slack_weight
            if weight is not None:
                check_positive(weight, f"{prefix}.singular_region_slack_weight")

    def __init__(self, config: PoseTask.Config | None = None) -> None:
        super().__init__(config)

    def declare_inputs(self, system: LeafSystem) -> TaskReader:
        pose = system.DeclareAbstractInputPort("desired_pose", AbstractValue.Make(RigidTransform()))
        velocity = system.DeclareAbstractInputPort(
            "desired_velocity", AbstractValue.Make(SpatialVelocity.Zero())
        )
        c = self.config
        axis = None if c.alpha_direction == "velocity" else _AXES.index(c.alpha_direction)
        fallback = _AXES.index(c.alpha_fallback_axis)
        floor = c.velocity_floor
        zero = np.zeros(3)

        def read(context: Context):
            X_WTd: RigidTransform = pose.Eval(context)
            R = X_WTd.rotation().matrix()
            p = X_WTd.translation()
            if velocity.HasValue(context):
                V = velocity.Eval(context)
                v, w = V.translational(), V.rotational()
            else:
                v, w = zero, zero
            x = R[:, fallback] if axis is None else R[:, axis]
            if axis is None:
                speed = math.sqrt(float(v @ v))
                if speed >= floor and 0.0 < speed < math.inf:  # an infinite v: invalid
                    x = v / speed
            out = np.empty(REFERENCE_SIZE)
            _task_frame(p, v, x, R[:, 2], out)
            # One sum for both: any entry NaN or infinite makes it so (R's are at most 1).
            if not math.isfinite(float(R.sum()) + float(w.sum())):
                out[0] = np.nan  # the tick's state invalid: the controller falls back
            return ContactReference.of_port_value(out), PoseTarget(R, np.array(w, float))

        return read

    def rows(self, controller) -> list[ConstraintRows]:
        c = self.config
        return [
            PosePositionRows(c.position_gain, c.position_slack_weight, c.max_position_correction),
            PoseOrientationRows(
                c.orientation_gain, c.orientation_slack_weight, c.max_orientation_correction
            ),
        ]


# ------------------------------------------------------------------- the point
class PointTask(_ConfiguredTask):
    """The tool tip at a desired point moving at a desired velocity, its orientation free
    but for the recipe's cone about a fixed axis.

    Inputs ``desired_position`` (3, p_WTd [m]) and ``desired_velocity`` (3, v_WTd [m/s];
    zero when unconnected). Rows: ``PosePositionRows`` (the velocity fed forward, the
    error corrected, the correction clipped). The task frame: p_WC = p_WTd, v_WC = v_WTd,
    z_C = ``axis`` (fixed in W: the cone's and beta_z's), x_C along the desired velocity,
    ``alpha_fallback`` (fixed in W) while the speed is below ``velocity_floor``.
    """

    inputs = ("desired_position", "desired_velocity")

    @dataclass
    class Config:
        """The position rows and the task frame's fixed directions."""

        gain: float = 20.0  # [1/s] as the pose task's position_gain
        slack_weight: float = 3e5  # [s^2/m^2] as the pose task's position_slack_weight
        max_correction: float = 0.1  # [m/s]
        axis: list[float] = field(default_factory=lambda: [0.0, 0.0, 1.0])  # z_C in W
        alpha_fallback: list[float] = field(default_factory=lambda: [1.0, 0.0, 0.0])  # in W
        velocity_floor: float = 1e-4  # [m/s]
        # [s^2] as the pose task's: the position rows push past the reach alike
        singular_region_slack_weight: float | None = 1e10

        def validate(self, prefix: str = "PointTask.Config") -> None:
            check_nonnegative(self.gain, f"{prefix}.gain")
            check_positive(self.slack_weight, f"{prefix}.slack_weight")
            if not self.max_correction > 0:
                raise ValueError(
                    f"{prefix}.max_correction = {self.max_correction}: must be > 0 (inf: no clip)"
                )
            _check_axis(self.axis, f"{prefix}.axis")
            _check_axis(self.alpha_fallback, f"{prefix}.alpha_fallback")
            check_nonnegative(self.velocity_floor, f"{prefix}.velocity_floor")
            weight = self.singular_region_slack_weight
            if weight is not None:
                check_positive(weight, f"{prefix}.singular_region_slack_weight")

    def __init__(self, config: PointTask.Config | None = None) -> None:
        super().__init__(config)

    def declare_inputs(self, system: LeafSystem) -> TaskReader:
        position = system.DeclareVectorInputPort("desired_position", 3)
        velocity = system.DeclareVectorInputPort("desired_velocity", 3)
        c = self.config
        z = _unit(np.asarray(c.axis, float))
        fallback = _unit(np.asarray(c.alpha_fallback, float))
        floor = c.velocity_floor
        zero = np.zeros(3)

        def read(context: Context):
            p = position.Eval(context)
            v = velocity.Eval(context) if velocity.HasValue(context) else zero
            speed = math.sqrt(float(v @ v))
            x = v / speed if speed >= floor and 0.0 < speed < math.inf else fallback
            out = np.empty(REFERENCE_SIZE)
            _task_frame(p, v, x, z, out)
            return ContactReference.of_port_value(out), None

        return read

    def rows(self, controller) -> list[ConstraintRows]:
        c = self.config
        return [PosePositionRows(c.gain, c.slack_weight, c.max_correction)]
