"""The paper's QP velocity controller as a discrete Drake system.

Notation: W world (robot base), E end-effector, T tool tip, P plate, C the task frame
(the plate's contact frame: x_C curve tangent, z_C plate normal). Positions [m], angles
[rad], time [s].

Methods (paper, Sec. VI-B):
  * 0 -- fulfil the constraints (singular region, tracking, orientation cone) only;
  * 1 -- also optimise eta3 with fixed weights ``w_alpha = w_beta`` (200);
  * 2 -- also optimise eta3 with ``w_alpha`` = 200 and ``w_beta = (1 - cos(phi)) w_alpha``
    computed every tick.

The QP is a recipe of ingredients (``systems.ingredients``; the paper's:
``ControllerConfig.recipe()``) on a task (``systems.tasks``; the paper's: ``PlateTask``),
built once with Drake's ``MathematicalProgram`` -- one stacked LinearConstraint, one
QuadraticCost (``systems.qp_terms.StackedQp``) -- updated in place each tick and solved
by Drake's ``OsqpSolver`` from the previous solution. Drake 1.51's OsqpSolver sets OSQP
up anew on every call and warm-starts it from the initial guess (``redres bench``'s
"warm_start" measures what the start saves: the benchmarks page).

Safe fallback: when an input is not finite, the solver fails, or its solution is not
finite, the command is **zero joint velocity** (hold still), the tick is counted in the
status (``fallback_count``) and nothing non-finite ever leaves the controller. With
joint acceleration or jerk limits (``joint_acceleration_limit``, ``joint_jerk_limit``)
the fallback brakes toward zero as hard as they allow (``fallback_command``), so that
the commands as sent stay within them on a fallback too.
"""

import copy
import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.solvers import OsqpSolver, SolverOptions
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from redres.systems.checks import (
    check_choice,
    check_nonnegative,
    check_positive,
    check_range,
)
from redres.systems.collision import CollisionParameters, CollisionState
from redres.systems.ingredients import (
    CollisionAvoidance,
    IngredientSetup,
    JointLimits,
    JointVelocityRegulariser,
    OrientationCone,
    Recipe,
    SingularRegionBound,
    TaskTracking,
    TransmissionRatios,
    check_rate_limit,
    task_recipe,
)
from redres.systems.kinematics import ArmKinematics
from redres.systems.measures import TaskMeasureWeights
from redres.systems.qp_terms import FusedTaskRows, JointLimitRows, StackedQp
from redres.systems.task_state import TaskState
from redres.systems.tasks import PlateTask, Task

__all__ = [
    "METHODS",
    "RATE_LIMIT_KEYS",
    "STATUS_INDEX",
    "STATUS_NAMES",
    "ColdStartTick",
    "StatusView",
    "OsqpSettings",
    "TaskQp",
    "TaskQpController",
    "ControllerConfig",
    "fallback_command",
    "status_index",
]

#: The paper's three methods (``ControllerConfig.method``).
METHODS = (0, 1, 2)


@dataclass
class OsqpSettings:
    """OSQP settings, through Drake's OsqpSolver."""

    # OSQP's tolerances: at 1e-4, a tick warm-started from the previous solution stops
    # after 25 iterations. How far that command is from the QP's exact solution, on the
    # ticks with and without a row at its bound, is measured on the precision page
    # (docs/explanation/data/precision.md, from experiments.bench.precision).
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000  # OSQP's default; a tick that needs more falls back safely
    # OSQP's polishing (an active-set refinement after its iterations) on every tick:
    # off. It costs time on every tick, and where OSQP's iterate guesses the active set
    # wrongly the command stays as far off as without it (the precision page);
    # polish_active below refines only the ticks with a row at its bound, and checks
    # the result.
    polishing: bool = False
    # Ruiz equilibration passes of OSQP's setup (its default: 10). Warm-started in the
    # closed loop, 1 pass converges in as many iterations, with the same command, and
    # saves setup time on every tick (redres bench, "osqp_settings").
    scaling: int = 1
    # Check the termination criteria every this many iterations (OSQP's own default, 25:
    # a tick then stops at 25 iterations at the earliest). 1 checks every iteration; with
    # eps 1e-7 and polishing on, it is the precise setting of the conditions study
    # (PRECISE, in experiments.reproduce).
    check_termination: int = 25
    # On a tick whose OSQP solution has a row at its bound (the singular-region row, the
    # orientation row, a joint bound; within eps_abs + eps_rel), replace it by the exact
    # solution: the KKT system of the rows at their bound solved after OSQP, the set
    # corrected by the multipliers' signs and the rows violated (StackedQp.polish); OSQP's
    # solution is kept when that does not settle. On such ticks OSQP's tolerances leave
    # the command off the QP's solution, mostly in the posture's motion (the precision
    # page measures how far, with and without this). Off: the commands of the runs
    # recorded so far are the shipped setting's.
    polish_active: bool = False

    def validate(self, prefix: str) -> None:
        if not isinstance(self.polish_active, bool):
            raise ValueError(
                f"{prefix}.polish_active = {self.polish_active!r}: must be true or false"
            )
        if self.check_termination < 1:
            raise ValueError(f"{prefix}.check_termination = {self.check_termination}: must be >= 1")
        check_positive(self.eps_abs, f"{prefix}.eps_abs")
        check_positive(self.eps_rel, f"{prefix}.eps_rel")
        if self.max_iter < 1:
            raise ValueError(f"{prefix}.max_iter = {self.max_iter}: must be >= 1")
        if self.scaling < 0:
            raise ValueError(f"{prefix}.scaling = {self.scaling}: must be >= 0")

    @classmethod
    def precise(cls) -> "OsqpSettings":
        """The precise setting: tolerances 1e-7, polishing on, the termination checked
        every iteration (and room for the iterations that takes)."""
        return cls(eps_abs=1e-7, eps_rel=1e-7, max_iter=20000, polishing=True,
                   check_termination=1)  # fmt: skip

    @property
    def polish_tolerance(self) -> float | None:
        """[1] How near its bound a row of OSQP's solution is taken as at it, relative to
        ``max(1, |bound|)``, by ``polish_active`` (None when off): OSQP's own primal
        tolerance, ``eps_abs + eps_rel``."""
        return self.eps_abs + self.eps_rel if self.polish_active else None

    def solver_options(self) -> SolverOptions:
        options = SolverOptions()
        sid = OsqpSolver.id()
        options.SetOption(sid, "eps_abs", float(self.eps_abs))
        options.SetOption(sid, "eps_rel", float(self.eps_rel))
        options.SetOption(sid, "max_iter", int(self.max_iter))
        options.SetOption(sid, "polishing", int(self.polishing))
        options.SetOption(sid, "scaling", int(self.scaling))
        if self.check_termination != 25:  # 25: OSQP's default, left as it always was
            options.SetOption(sid, "check_termination", int(self.check_termination))
        return options


@dataclass
class ControllerConfig:
    """The QP's gains, bounds and weights (the ``controller`` section of a run's
    configuration): :meth:`recipe` makes the paper's recipe of them
    (``systems.ingredients``), the plate task's tracking rows take ``k1``, ``w1`` and
    ``feedforward``. Where the paper gives a value, it is the default; where it gives
    none (gains, bounds, slack and joint weights), the comment says why we chose ours."""

    # 0: constraints only; 1: + eta3, w_beta fixed; 2: + eta3, w_beta computed.
    method: int = 2
    feedforward: bool = False  # add v_WC to the tracking row (off in the paper)
    formulation: str = "velocity"  # eta3 as velocity ratios (maximised) or force (minimised)
    control_rate: float = 200.0  # [Hz] the paper's rate
    w_alpha: float = 200.0  # weight of alpha_x in eta3 (paper)
    w_beta: float = 200.0  # weight of beta_z in eta3 for method 1 (paper)
    # [s^2/rad^2] the diagonal of Q in qdot^T Q qdot. It sets how fast the posture drifts
    # under the eta3 term: |qdot| ~ |grad eta3| / (2 Q), so that the posture changes by
    # radians over the whole curve, not per second.
    joint_velocity_weight: float = 1000.0
    k0: float = 1.0  # [1/s] eta0 may approach b0 no faster than with a 1 s time constant
    # Singular-region bound on eta0 (sqrt(det(J J^T)) of the 6 x 7 J, in m^3 per rad^6):
    # about a quarter of the default start's eta0, so that the start is well outside.
    b0: float = 0.03
    # Slack weights make the rows nearly hard. Against qdot^T Q qdot, a row
    # g^T qdot + nu >= d leaves the slack nu = d q / (q + w |g|^2): at the gradients of
    # eta0 the default task meets, a fraction of a percent of the demanded rate undone.
    w0: float = 1e8
    # [1/s] tracking gain: a 0.2 s time constant (40 ticks at 200 Hz, far from the one-tick
    # delay limit); without feed-forward the tool lags by |v_WC| / k1 <= 0.7 mm.
    k1: float = 5.0
    # The tracking slack: the tool velocity is damped by q / (q + w1 alpha^2), a small
    # fraction at the ratios alpha of the default task.
    w1: float = 1e7
    k2: float = 1.0  # [1/s] same time constant as the eta0 row
    b2: float = math.cos(math.pi / 6)  # orientation cone: 30 deg (paper)
    w2: float = 1e7  # as w0: near the cone's edge, a small fraction left undone
    position_limit_margin: float = 0.02  # [rad] stay this far inside each position limit
    velocity_limit_scale: float = 1.0  # fraction of the model's velocity limits allowed
    # [rad/s^2] |qdot - qdot_prev| / h <= this (h the control period), on the command
    # from the previous one: one value for every joint or one per joint (chain order);
    # null: no limit (the paper's PR2). The joint-limit bounds tightened (qp_terms.
    # JointLimitRows: what gives in a conflict).
    joint_acceleration_limit: list[float] | float | None = None
    # [rad/s^3] |qdot - 2 qdot_prev + qdot_prev2| / h^2 <= this: as above.
    joint_jerk_limit: list[float] | float | None = None
    active_tolerance: float = 1e-6  # a row within this of its bound is reported active
    solver: OsqpSettings = field(default_factory=OsqpSettings)
    # Where the measures' J_t (eta0, alpha, beta, gamma, cos(phi), their gradients) is
    # taken: "tool" (the tool tip T) or the name of a frame of the model, at whose origin,
    # in W (systems.measure_point; the PR2's wrist centre: "l_wrist_roll_link"). The
    # paper leaves it open (J_be = J_bt); tracking stays at the tool tip.
    measure_point: str = "tool"
    # Collision avoidance rows (systems.collision), for a diagram with obstacles or
    # self_collision on.
    collision: CollisionParameters = field(default_factory=CollisionParameters)

    #: The methods ``method`` takes (a subclass may take more).
    METHODS = METHODS

    @property
    def control_period(self) -> float:
        """[s]"""
        return 1.0 / self.control_rate

    @property
    def optimises_task_measure(self) -> bool:
        """Methods 1 and 2 add the eta3 term to the QP; method 0 does not."""
        return self.method in (1, 2)

    @property
    def rate_limited(self) -> bool:
        """True when an acceleration or a jerk limit is set."""
        return self.joint_acceleration_limit is not None or self.joint_jerk_limit is not None

    def check_joint_count(self, num_joints: int, prefix: str = "controller") -> None:
        """Raises ValueError when a per-joint rate limit does not have one entry per
        joint of the arm (``num_joints``)."""
        for name in RATE_LIMIT_KEYS:
            value = getattr(self, name)
            if isinstance(value, list) and len(value) not in (1, num_joints):
                raise ValueError(
                    f"{prefix}.{name} = {value}: must be one value or {num_joints} (one "
                    f"per joint of the arm), got {len(value)}"
                )

    def measure_weights(self) -> TaskMeasureWeights:
        """The weights of eta3, the one rule for the QP, the measures and the status:
        ``w_beta`` fixed for method 1, computed every tick (``(1 - cos(phi)) w_alpha``)
        for every other method (method 2's rule; for method 0 it weighs only the eta3
        that is logged, its QP has no eta3 term)."""
        return TaskMeasureWeights(self.w_alpha, self.w_beta if self.method == 1 else None)

    def recipe(self) -> Recipe:
        """The paper's recipe of this section (``systems.ingredients``): the
        singular-region bound (k0, b0, w0), the task's tracking rows, the orientation
        cone (k2, b2, w2), the joint limits, the collision rows (``collision.enabled``),
        the transmission ratios (methods 1 and 2: ``measure_weights``, ``formulation``)
        and the joint-velocity regulariser (``joint_velocity_weight``), in this order.
        Built from the section as it is now: edit the section, call it again."""
        ingredients = [
            SingularRegionBound(SingularRegionBound.Config(self.k0, self.b0, self.w0)),
            TaskTracking(),
            OrientationCone(OrientationCone.Config(self.k2, self.b2, self.w2)),
            JointLimits(
                JointLimits.Config(
                    self.position_limit_margin, self.velocity_limit_scale,
                    copy.deepcopy(self.joint_acceleration_limit),
                    copy.deepcopy(self.joint_jerk_limit),
                )
            ),
        ]  # fmt: skip
        if self.collision.enabled:
            config = CollisionAvoidance.Config.from_parameters(self.collision)
            ingredients.append(CollisionAvoidance(config))
        if self.optimises_task_measure:
            weights = self.measure_weights()
            ingredients.append(
                TransmissionRatios(
                    TransmissionRatios.Config(weights.w_alpha, weights.w_beta, self.formulation)
                )
            )
        weight = copy.deepcopy(self.joint_velocity_weight)
        ingredients.append(JointVelocityRegulariser(JointVelocityRegulariser.Config(weight)))
        return Recipe(ingredients)

    def _validate_method(self, prefix: str) -> None:
        check_choice(self.method, f"{prefix}.method", type(self).METHODS)

    def validate(self, prefix: str = "controller") -> None:
        """Raises ValueError naming the first field out of range."""
        self._validate_method(prefix)
        check_choice(self.formulation, f"{prefix}.formulation", ("velocity", "force"))
        check_positive(self.control_rate, f"{prefix}.control_rate")
        for name in ("w_alpha", "w_beta", "k0", "b0", "k1", "k2"):
            check_nonnegative(getattr(self, name), f"{prefix}.{name}")
        for name in ("joint_velocity_weight", "w0", "w1", "w2"):
            check_positive(getattr(self, name), f"{prefix}.{name}")
        check_range(self.b2, f"{prefix}.b2", 0.0, 1.0, low_open=True, why="the cosine of the cone")
        check_nonnegative(self.position_limit_margin, f"{prefix}.position_limit_margin")
        check_range(self.velocity_limit_scale, f"{prefix}.velocity_limit_scale", 0.0, 1.0, True)
        check_nonnegative(self.active_tolerance, f"{prefix}.active_tolerance")
        for name in RATE_LIMIT_KEYS:
            check_rate_limit(getattr(self, name), f"{prefix}.{name}")
        if not isinstance(self.measure_point, str) or not self.measure_point:
            raise ValueError(
                f"{prefix}.measure_point = {self.measure_point!r}: must be 'tool' or the name "
                "of a frame of the model"
            )
        self.solver.validate(f"{prefix}.solver")
        self.collision.validate(f"{prefix}.collision")


#: The controller's keys of the command's rate limits (``ControllerConfig``).
RATE_LIMIT_KEYS = ("joint_acceleration_limit", "joint_jerk_limit")


#: The entries of the controller's ``status`` output, in order.
STATUS_NAMES = (
    "solver_success",  # 1 when OSQP solved this tick's QP
    "fallback",  # 1 when this tick's command is the safe zero-velocity fallback
    "fallback_count",  # fallback ticks so far
    "nu0",  # slack of the singular-region row [1/s]
    "nu1_norm",  # |slack| of the tracking row [m/s]
    "nu2",  # slack of the orientation row [1/s]
    "singularity_row_active",  # 1 when the eta0 row is at its bound
    "orientation_row_active",  # 1 when the eta2 row is at its bound
    "joint_limits_active",  # how many joint bounds (velocity/position/rate) are at their bound
    "solver_iterations",  # OSQP iterations
    "w_beta",  # this tick's weight of beta_z in eta3 (measure_weights; in the QP for 1, 2)
)
#: The one name -> index map of the status vector.
STATUS_INDEX: dict[str, int] = {name: i for i, name in enumerate(STATUS_NAMES)}
_S = STATUS_INDEX
_FALLBACK_COUNT = _S["fallback_count"]
_W_BETA = _S["w_beta"]
#: The status vector by name: ``StatusView(status).fallback_count`` (Drake's namedview).
StatusView = namedview("StatusView", STATUS_NAMES)


def status_index(name: str) -> int:
    """Index of ``name`` in the status vector."""
    return STATUS_INDEX[name]


class TaskQp:
    """The controller's QP and its solve, usable without a Drake context (tests,
    benchmarks, scripts).

    ``step(state, previous_fallbacks, guess)`` is the tick as a pure function: it
    returns ``(qdot [rad/s], status, next_guess)``, the guess being OSQP's start (the
    previous tick's solution, ``num_guess`` values). ``TaskQpController`` keeps the
    guess and the status in its Context. ``solve(state)`` is a convenience for scripts
    that tick one QP in sequence: it keeps the last solution on this object and returns
    ``(qdot, status)``; no system calls it.

    The QP is ``recipe`` (``systems.ingredients``; None: ``task_recipe(params, task)``,
    the paper's with the task's own singular-region weight) built on ``task``
    (``systems.tasks``; None: the paper's ``PlateTask``). The paper's recipe on the
    plate task is written by one compiled call a tick
    (``qp_terms.FusedTaskRows``); any other recipe piece by piece, each through its own
    ``fill``.

    With collision rows (``collision`` and a ``CollisionAvoidance`` in the recipe) there
    are two programs: ``program`` (every row) for the ticks with a pair within the
    influence distance, and ``clear_program`` (the same without the collision block,
    whose slacks are the full program's last variables) for the ticks without: such a
    tick is solved as a run without obstacles solves it, bit for bit, from the head of
    the one guess (``num_guess`` is the full program's size; the collision slacks start
    from zero).

    The parameters are copied at construction: editing the caller's
    ``ControllerConfig`` afterwards changes nothing here (the recipe is built once, into
    pieces of this QP's own).
    """

    def __init__(
        self,
        kin: ArmKinematics,
        params: ControllerConfig,
        solver=None,
        collision: bool = False,
        task: Task | None = None,
        recipe: Recipe | None = None,
    ) -> None:
        """``collision``: the states carry a CollisionState; with a
        ``CollisionAvoidance`` in the recipe, the QP has its CollisionRows."""
        params = copy.deepcopy(params)
        self._params = params
        self._n = kin.num_joints
        self._dt = params.control_period
        self._active_tolerance = params.active_tolerance
        self._polish = params.solver.polish_tolerance
        self.task = PlateTask() if task is None else task
        if recipe is None:
            params.check_joint_count(self._n)
            recipe = task_recipe(params, self.task)
        setup = IngredientSetup(kin, self._dt, self.task, params, collision)
        built = recipe.build(setup)
        self.recipe = recipe
        transmission = built.transmission
        self._weights = params.measure_weights() if transmission is None else transmission.weights
        self.limits = built.limits
        #: The tick needs the previous two commands (``step``'s ``previous_commands``).
        self.rate_limited = self.limits.rate_limited
        self.collision_rows = built.collision
        rows = built.rows
        costs = built.costs
        # The paper's pieces and cost written in one compiled call each tick (None for
        # another recipe: each piece writes its own).
        block = FusedTaskRows.fuse(rows, costs)

        def program(pieces) -> StackedQp:
            return StackedQp(
                self._n,
                pieces,
                built.joint_velocity_weight,
                costs,
                params.solver.solver_options(),
                solver,
                block,
            )

        self.program = program(rows)
        self._full = self._layout(self.program)
        # With collision rows: the same program without them, solved on the ticks with
        # no pair within the influence distance (most ticks, and every tick of obstacles
        # far away): the rows' empty block (max_rows rows and slacks) would cost OSQP
        # time for nothing. The collision slacks are the last variables of the full
        # program, so its guess's head is this one's guess (one guess in the Context).
        self.clear_program = None
        self._clear = None
        if self.collision_rows is not None:
            self.clear_program = program([p for p in rows if p is not self.collision_rows])
            self._clear = self._layout(self.clear_program)
            self._no_collision_slacks = np.zeros(
                self.program.num_vars - self.clear_program.num_vars
            )
        self._success = _S["solver_success"]
        self._iterations = _S["solver_iterations"]
        self._last = self.initial_guess()
        self._zero = np.zeros(self._n)

    def _layout(self, program: StackedQp):
        """What a tick reads of ``program``: the program, the status entries its report
        fills, and the views of the joint limits' bounds (written in place by every
        update)."""
        report_index = np.array([_S[k] for k in program.report_names], dtype=int)
        return program, report_index, program.qdot_bounds(self.limits)

    @property
    def params(self) -> ControllerConfig:
        """A copy of the parameters this QP was built with."""
        return copy.deepcopy(self._params)

    @property
    def num_joints(self) -> int:
        return self._n

    @property
    def num_guess(self) -> int:
        """The size of OSQP's start: qdot and the slacks."""
        return self.program.num_vars

    def initial_guess(self) -> np.ndarray:
        """The first tick's start (and the start after a failed tick): zero."""
        return np.zeros(self.program.num_vars)

    def step(
        self, state: TaskState, previous_fallbacks: float, guess: np.ndarray,
        previous_commands=None,
    ):  # fmt: skip
        """One tick from ``guess``: joint velocities [rad/s] (n,), the status vector
        (STATUS_NAMES) and the next tick's guess (this solution; zero after a fallback).

        ``previous_commands``: ``(u1, u2)`` [rad/s], the previous command and the one
        before it, which the acceleration and jerk limits start from (``rate_limited``
        only; None: both zero, the arm at rest)."""
        status = np.zeros(len(STATUS_NAMES))
        status[_FALLBACK_COUNT] = previous_fallbacks
        if self.rate_limited:
            if previous_commands is None:
                previous_commands = (self._zero, self._zero)
            self.limits.set_previous_commands(*previous_commands)
        if not state.valid:
            return self._fallback(status)
        status[_W_BETA] = self._weights.w_beta_at(state.measures.cos_phi)
        clear = self._clear is not None and (
            state.collision is None or not state.collision.num_pairs
        )
        program, report_index, (lower, upper) = self._clear if clear else self._full
        program.update(state, self._dt)
        if clear and guess is not None:
            guess = guess[: program.num_vars]
        solved = program.solve_command(
            guess, (lower, upper), self._active_tolerance, status, report_index, self._polish
        )
        if solved is None:
            return self._fallback(status)
        # OSQP meets bounds to its tolerance; the command meets them exactly.
        qdot, x, iterations = solved  # x: a new array of Drake's (the next tick's guess)
        status[self._success] = 1.0
        status[self._iterations] = iterations
        if clear:  # the next guess has the full program's size: no collision slack
            x = np.concatenate((x, self._no_collision_slacks))
        return qdot, status, x

    def solve(self, state: TaskState, previous_fallbacks: float = 0.0, previous_commands=None):
        """:meth:`step` from the last solution this object found (for scripts):
        ``(qdot [rad/s], status)``."""
        qdot, status, self._last = self.step(
            state, previous_fallbacks, self._last, previous_commands
        )
        return qdot, status

    def _fallback(self, status: np.ndarray):
        status[_S["fallback"]] = 1.0
        status[_S["fallback_count"]] += 1.0
        status[_S["solver_success"]] = 0.0
        return fallback_command(self.limits, self._dt), status, self.initial_guess()


def fallback_command(limits: JointLimitRows, dt: float) -> np.ndarray:
    """The safe fallback's command [rad/s]: zero joint velocity; with acceleration or jerk
    limits (``limits.rate_limited``, the previous commands set), the command nearest zero
    that they allow -- braking as hard as allowed, zero once reached."""
    if not limits.rate_limited:
        return np.zeros(limits.size)
    lower, upper = limits.command_window(dt)
    return np.clip(0.0, lower, upper)


_COLD_FALLBACK = status_index("fallback")
_COLD_COUNT = status_index("fallback_count")
_COLD_SUCCESS = status_index("solver_success")
_COLD_LIMITS = status_index("joint_limits_active")


class ColdStartTick:
    """A tick that carries no solver start from tick to tick (a controller that solves
    each tick afresh):
    subclasses write ``step(state, previous_fallbacks, guess)`` -> ``(qdot, status,
    None)``; ``solve(state)`` is ``(qdot [rad/s], status)`` for scripts."""

    #: No solver start is carried from tick to tick (VelocityController's guess).
    num_guess = 0
    #: Whether ``step`` takes ``previous_commands`` (acceleration or jerk limits).
    rate_limited = False

    def initial_guess(self) -> None:
        return None

    @staticmethod
    def new_status(previous_fallbacks: float) -> np.ndarray:
        """A tick's status (STATUS_NAMES) before it is solved: zeros but the fallback
        count so far (no slacks nor iterations: these ticks report none)."""
        status = np.zeros(len(STATUS_NAMES))
        status[_COLD_COUNT] = previous_fallbacks
        return status

    @staticmethod
    def solved(status: np.ndarray, joints_at_limit: int, success: float = 1.0) -> np.ndarray:
        """``status`` of a tick whose command is applied: ``solver_success`` (0 for one
        applied without success, e.g. a solver that could only scale its answer down) and
        the joints at a limit."""
        status[_COLD_SUCCESS] = success
        status[_COLD_LIMITS] = float(joints_at_limit)
        return status

    @staticmethod
    def fell_back(status: np.ndarray) -> np.ndarray:
        """``status`` of a tick that fell back: flagged, counted, not a success."""
        status[_COLD_FALLBACK] = 1.0
        status[_COLD_COUNT] += 1.0
        status[_COLD_SUCCESS] = 0.0
        return status

    def solve(self, state: TaskState, previous_fallbacks: float = 0.0):
        """One tick: ``(qdot [rad/s] (n,), status (STATUS_NAMES))``."""
        qdot, status, _ = self.step(state, previous_fallbacks, None)
        return qdot, status


class VelocityController(LeafSystem):
    """A joint-velocity controller of the tracing diagram: a periodic discrete update at
    the control rate that reads the ``task_state`` port and holds its command.

    ``tick.step(state, previous_fallback_count, guess)`` returns ``(qdot, status,
    next_guess)``. Everything a tick hands to the next -- the command, the status
    (STATUS_NAMES, with the fallback count) and the solver's start ``guess``
    (``tick.num_guess`` values; none for a tick without one) -- is discrete state, so it
    lives in the Context: two contexts of one diagram never share it, and a context
    re-initialised starts afresh. A tick with acceleration or jerk limits
    (``tick.rate_limited``) also gets ``previous_commands=(u1, u2)``: the command held
    (u1) and the one before it (u2, discrete state too); both zero in a new Context (the
    arm at rest).
    """

    def __init__(self, tick, num_joints: int, control_period: float) -> None:
        super().__init__()
        self._tick = tick
        self._state_port = self.DeclareAbstractInputPort(
            "task_state", AbstractValue.Make(TaskState.placeholder(num_joints))
        )
        self._command_index = self.DeclareDiscreteState(num_joints)
        self._status_index = self.DeclareDiscreteState(len(STATUS_NAMES))
        self._guess_index = None
        if tick.num_guess:
            self._guess_index = self.DeclareDiscreteState(tick.initial_guess())
        self._previous_index = None
        if getattr(tick, "rate_limited", False):
            self._previous_index = self.DeclareDiscreteState(num_joints)
        self.DeclarePeriodicDiscreteUpdateEvent(
            period_sec=control_period, offset_sec=0.0, update=self._update
        )
        self.DeclareStateOutputPort("commanded_velocity", self._command_index)
        self.DeclareStateOutputPort("status", self._status_index)

    def _task_state(self, context: Context) -> TaskState:
        return self._state_port.Eval(context)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        # One DiscreteValues read and whole-group set_value: of the pybind ways to
        # read and write the groups, the fewest calls (a tick pays for each).
        state = self._task_state(context)
        held = context.get_discrete_state()
        previous = held.get_value(self._status_index)[_FALLBACK_COUNT]
        guess = None
        if self._guess_index is not None:
            guess = held.get_value(self._guess_index)
        if self._previous_index is None:
            qdot, status, guess = self._tick.step(state, previous, guess)
        else:
            u1 = held.get_value(self._command_index)
            u2 = held.get_value(self._previous_index)
            qdot, status, guess = self._tick.step(state, previous, guess, (u1, u2))
            discrete_state.set_value(self._previous_index, u1)
        discrete_state.set_value(self._command_index, qdot)
        discrete_state.set_value(self._status_index, status)
        if self._guess_index is not None:
            discrete_state.set_value(self._guess_index, guess)


class TaskQpController(VelocityController):
    """The QP velocity controller: a periodic discrete update at the control rate.

    .. pydrake_system::

        name: TaskQpController
        input_ports:
        - task_state
        output_ports:
        - commanded_velocity
        - status

    ``task_state``: the ``TaskState`` of the MeasureEvaluator (kinematics, measures and
    gradients, the reference), an abstract value. ``commanded_velocity``: qdot [rad/s]
    (n), held between ticks (zero before the first tick). ``status``: see
    ``STATUS_NAMES`` (read it by name with ``StatusView``). With ``collision``, one more
    input ``collision_state`` (the ``CollisionState`` of a
    ``systems.collision.CollisionEvaluator``), which each tick's state carries to the
    QP's ``CollisionRows``. ``task`` and ``recipe``: as :class:`TaskQp` takes them.
    """

    def __init__(
        self,
        kin: ArmKinematics,
        params: ControllerConfig,
        solver=None,
        collision: bool = False,
        task: Task | None = None,
        recipe: Recipe | None = None,
    ) -> None:
        super().__init__(
            TaskQp(kin, params, solver, collision, task, recipe),
            kin.num_joints,
            params.control_period,
        )
        self._collision_port = None
        if collision:
            self._collision_port = self.DeclareAbstractInputPort(
                "collision_state", AbstractValue.Make(CollisionState.empty(kin.num_joints))
            )

    def _task_state(self, context: Context) -> TaskState:
        state = self._state_port.Eval(context)
        if self._collision_port is None:
            return state
        collision = self._collision_port.Eval(context)
        if not collision.num_pairs:
            return state  # no pair near: the QP without its collision rows (TaskQp.step)
        return dataclasses.replace(state, collision=collision)

    @property
    def qp(self) -> TaskQp:
        return self._tick
