"""The controller's QP as a recipe of ingredients, each a row block or a cost with its
own configuration, the way Drake's ``DifferentialInverseKinematicsSystem`` takes a
``Recipe`` of ``Ingredient``\\ s.

Notation: W world, T tool tip, C the task frame of the tick (``systems.tasks``). ``qdot``
[rad/s] are the chain's joint velocities the QP decides; each slacked row block has its
slack ``nu`` and its weight ``w |nu|^2`` in the cost.

The ingredients of the paper's recipe (``ControllerConfig.recipe()``, in this order)::

    SingularRegionBound   grad(eta0)^T qdot + nu0 >= -k0 (eta0 - b0)        (1 row)
    TaskTracking          the task's rows (the plate's: J_t qdot + nu1 = ...)
    OrientationCone       grad(eta2)^T qdot + nu2 >= -k2 (eta2 - b2)        (1 row)
    JointLimits           q + dt qdot within the limits, |qdot| <= v_max, the rate limits
    CollisionAvoidance    a velocity damper per pair near the arm        (with obstacles)
    TransmissionRatios    c^T qdot, c = -/+ grad(eta3)                   (methods 1, 2)
    JointVelocityRegulariser  qdot^T Q qdot

A user's own ingredient, from Python: a ``qp_terms.ConstraintRows`` (rows ``lower <= A
qdot + nu <= upper``; ``rows(state, dt)`` returns them, with an optional slack weight) or
a ``qp_terms.LinearCost`` (``linear_term(state)``), put in the recipe as it is; or an
:class:`Ingredient` whose ``build(setup)`` returns such pieces. What a piece gets: once,
``bind(setup)`` with the :class:`IngredientSetup` (the plant, the chain's kinematics, the
control period); every tick, the ``TaskState`` (the plant's whole q in ``positions``, the
chain's q, its kinematics -- tool pose, J, dJ/dq -- every measure with its gradient, the
task frame) and the control period ``dt``.

A controller given no recipe is built with :func:`task_recipe`: the paper's
(``ControllerConfig.recipe()``), with the task's own slack weight for the
singular-region bound where the task has one (the pose and point tasks).

How the recipe becomes the QP (:meth:`Recipe.build`): the rows in the recipe's order, the
task's rows where ``TaskTracking`` stands (first, when the recipe has none), the
collision rows last (a tick without a pair near is solved without them, from the head of
the same guess); one ``JointLimits`` exactly (the command is clamped into its bounds,
and a fallback brakes within its rate limits); the costs summed; the regularisers'
weights summed (none: no cost on qdot itself).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from redres.systems.checks import check_choice, check_nonnegative, check_positive, check_range
from redres.systems.collision import CollisionParameters, CollisionRows
from redres.systems.kinematics import ArmKinematics
from redres.systems.measures import TaskMeasureWeights
from redres.systems.qp_terms import (
    ConstraintRows,
    JointLimitRows,
    LinearCost,
    OrientationRow,
    SingularityRow,
    TaskMeasureCost,
)
from redres.systems.tasks import Task

__all__ = [
    "BuiltRecipe",
    "CollisionAvoidance",
    "Ingredient",
    "IngredientSetup",
    "JointLimits",
    "JointVelocityRegulariser",
    "JointVelocityWeight",
    "OrientationCone",
    "Recipe",
    "SingularRegionBound",
    "TaskTracking",
    "TransmissionRatios",
    "check_rate_limit",
    "task_recipe",
]


@dataclass(frozen=True)
class IngredientSetup:
    """What an ingredient gets once, when a controller is built from its recipe.

    Attributes:
      kinematics: the chain's ``ArmKinematics`` (its plant, joints, limits, and where the
        chain's q and qdot sit in the plant's: ``position_indices``, ``velocity_indices``).
      control_period: [s] the controller's period (every tick's ``dt``).
      task: the controller's task (``systems.tasks``).
      controller: the ``ControllerConfig`` the controller is built with.
      collision: the tick's states carry a ``CollisionState`` (the controller reads a
        collision evaluator).
    """

    kinematics: ArmKinematics
    control_period: float
    task: Task
    controller: object
    collision: bool = False

    @property
    def plant(self):
        """The user's ``MultibodyPlant`` the chain is read from."""
        return self.kinematics.plant

    @property
    def num_joints(self) -> int:
        return self.kinematics.num_joints


class Ingredient:
    """One entry of a :class:`Recipe`: ``build(setup)`` returns the pieces it adds to the
    QP (``ConstraintRows``, ``LinearCost``, ``JointVelocityWeight``), new ones for each
    controller built. The built-in ingredients hold their ``config`` (a dataclass, its
    fields with units, checked when the ingredient is made)."""

    def build(self, setup: IngredientSetup) -> list:
        raise NotImplementedError

    def __repr__(self) -> str:
        config = getattr(self, "config", None)
        return f"{type(self).__name__}({'' if config is None else config})"


def check_rate_limit(value, name: str) -> None:
    """None, a number > 0 or a non-empty list of them (inf allowed: no limit there)."""
    if value is None:
        return
    values = value if isinstance(value, list) else [value]
    if not values:
        raise ValueError(f"{name} = []: must be null, one value or one per joint")
    for i, v in enumerate(values):
        where = f"{name}[{i}]" if isinstance(value, list) else name
        if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
            raise ValueError(f"{where} = {v!r}: must be > 0 (or .inf: no limit)")


# ------------------------------------------------------------------ the bounds
class SingularRegionBound(Ingredient):
    """Out of the singular region: ``grad(eta0)^T qdot + nu0 >= -gain (eta0 - bound)``,
    eta0 = sqrt(det(J J^T)) (``qp_terms.SingularityRow``): eta0 may approach the bound no
    faster than with the time constant 1/gain; the slack ``nu0`` [1/s] gives way only as
    much as its weight lets it against the rows it conflicts with."""

    @dataclass
    class Config:
        gain: float = 1.0  # [1/s] k0: eta0 nears the bound no faster than 1/gain allows
        bound: float = 0.03  # b0, eta0's lower bound (eta0 in m^3 per rad^6)
        slack_weight: float = 1e8  # [s^2] w0: how hard the bound is against other rows

        def validate(self, prefix: str = "SingularRegionBound.Config") -> None:
            check_nonnegative(self.gain, f"{prefix}.gain")
            check_nonnegative(self.bound, f"{prefix}.bound")
            check_positive(self.slack_weight, f"{prefix}.slack_weight")

    def __init__(self, config: SingularRegionBound.Config | None = None) -> None:
        self.config = SingularRegionBound.Config() if config is None else config
        self.config.validate()

    def build(self, setup: IngredientSetup) -> list:
        c = self.config
        return [SingularityRow(c.gain, c.bound, c.slack_weight)]


class OrientationCone(Ingredient):
    """z_T in a cone about the task frame's z_C: ``grad(eta2)^T qdot + nu2 >= -gain (eta2
    - bound)``, eta2 = z_T . z_C, ``bound`` the cosine of the cone's half-angle
    (``qp_terms.OrientationRow``)."""

    @dataclass
    class Config:
        gain: float = 1.0  # [1/s] k2: z_T nears the cone's edge no faster than this
        bound: float = float(np.cos(np.pi / 6))  # b2: cos of the half-angle (30 deg)
        slack_weight: float = 1e7  # [s^2] w2: how hard the cone is against other rows

        def validate(self, prefix: str = "OrientationCone.Config") -> None:
            check_nonnegative(self.gain, f"{prefix}.gain")
            check_range(
                self.bound, f"{prefix}.bound", 0.0, 1.0, low_open=True,
                why="the cosine of the cone",
            )  # fmt: skip
            check_positive(self.slack_weight, f"{prefix}.slack_weight")

    def __init__(self, config: OrientationCone.Config | None = None) -> None:
        self.config = OrientationCone.Config() if config is None else config
        self.config.validate()

    def build(self, setup: IngredientSetup) -> list:
        c = self.config
        return [OrientationRow(c.gain, c.bound, c.slack_weight)]


class TaskTracking(Ingredient):
    """Where the task's own tracking rows go in the recipe (``Task.rows``: their gains
    and slack weights are the task's)."""

    config = None

    def build(self, setup: IngredientSetup) -> list:
        return list(setup.task.rows(setup.controller))


class JointLimits(Ingredient):
    """Hard bounds on qdot (``qp_terms.JointLimitRows``): ``q + dt qdot`` within the
    plant's position limits shrunk by ``position_margin``, ``|qdot|`` within
    ``velocity_scale`` times its velocity limits, and, when given, the acceleration and
    jerk limits on the command after the previous ones (one value or one per joint, chain
    order; None: none)."""

    @dataclass
    class Config:
        position_margin: float = 0.02  # [rad] stay this far inside each position limit
        velocity_scale: float = 1.0  # fraction of the plant's velocity limits allowed
        # [rad/s^2] |qdot - qdot_prev| / dt at most this; None: no limit
        acceleration_limit: list[float] | float | None = None
        # [rad/s^3] |qdot - 2 qdot_prev + qdot_prev2| / dt^2 at most this; None: no limit
        jerk_limit: list[float] | float | None = None

        def validate(self, prefix: str = "JointLimits.Config") -> None:
            check_nonnegative(self.position_margin, f"{prefix}.position_margin")
            check_range(self.velocity_scale, f"{prefix}.velocity_scale", 0.0, 1.0, True)
            check_rate_limit(self.acceleration_limit, f"{prefix}.acceleration_limit")
            check_rate_limit(self.jerk_limit, f"{prefix}.jerk_limit")

    def __init__(self, config: JointLimits.Config | None = None) -> None:
        self.config = JointLimits.Config() if config is None else config
        self.config.validate()

    def build(self, setup: IngredientSetup) -> list:
        c = self.config
        kin = setup.kinematics
        n = kin.num_joints
        for name in ("acceleration_limit", "jerk_limit"):
            value = getattr(c, name)
            if isinstance(value, list) and len(value) not in (1, n):
                raise ValueError(
                    f"JointLimits.Config.{name} = {value}: must be one value or {n} (one per "
                    f"joint of the chain), got {len(value)}"
                )
        return [
            JointLimitRows(
                kin.position_lower_limits, kin.position_upper_limits,
                c.velocity_scale * kin.velocity_limits, c.position_margin,
                c.acceleration_limit, c.jerk_limit,
            )
        ]  # fmt: skip


class CollisionAvoidance(Ingredient):
    """A velocity damper per pair within the influence distance, closest first
    (``collision.CollisionRows``): ``n^T (J_WCa - J_WCb) qdot + nu_c >= -gain (d -
    safety_distance) - n^T (u_WCa - u_WCb)``, at most ``max_rows`` rows. Only in a
    controller that reads a collision evaluator (which pairs are checked, and within
    which distance, is the evaluator's: ``CollisionParameters``)."""

    @dataclass
    class Config:
        gain: float = 1.0  # [1/s] how fast a pair may close in on the safety distance
        safety_distance: float = 0.02  # [m] the distance the rows keep
        slack_weight: float = 1e9  # [s^2/m^2] above every other row's: the arm stays apart
        max_rows: int = 8  # the rows' number, fixed: the closest pairs get one

        def validate(self, prefix: str = "CollisionAvoidance.Config") -> None:
            check_positive(self.gain, f"{prefix}.gain")
            check_nonnegative(self.safety_distance, f"{prefix}.safety_distance")
            check_positive(self.slack_weight, f"{prefix}.slack_weight")
            if not isinstance(self.max_rows, int) or self.max_rows < 1:
                raise ValueError(f"{prefix}.max_rows = {self.max_rows}: must be an integer >= 1")

        @classmethod
        def from_parameters(cls, params: CollisionParameters) -> CollisionAvoidance.Config:
            """The rows' settings of a ``controller.collision`` section."""
            return cls(params.gain, params.safety_distance, params.slack_weight, params.max_rows)

    def __init__(self, config: CollisionAvoidance.Config | None = None) -> None:
        self.config = CollisionAvoidance.Config() if config is None else config
        self.config.validate()

    def build(self, setup: IngredientSetup) -> list:
        if not setup.collision:
            return []
        c = self.config
        return [CollisionRows(c.gain, c.safety_distance, c.slack_weight, c.max_rows)]


# ------------------------------------------------------------------ the costs
class TransmissionRatios(Ingredient):
    """The task measure eta3 as a linear cost (``qp_terms.TaskMeasureCost``): in the
    ``velocity`` formulation eta3 = w_alpha alpha_x + w_beta beta_z is maximised, in the
    ``force`` formulation eta3 = w_alpha gamma_x + w_beta gamma_z minimised (x_C and z_C
    of the task frame). ``w_beta`` fixed (the paper's method 1) or None: computed each
    tick as ``(1 - cos(phi)) w_alpha`` (method 2)."""

    @dataclass
    class Config:
        w_alpha: float = 200.0  # weight of alpha_x (gamma_x)
        w_beta: float | None = None  # weight of beta_z (gamma_z); None: computed each tick
        formulation: str = "velocity"  # "velocity" (maximised) or "force" (minimised)

        def validate(self, prefix: str = "TransmissionRatios.Config") -> None:
            check_nonnegative(self.w_alpha, f"{prefix}.w_alpha")
            if self.w_beta is not None:
                check_nonnegative(self.w_beta, f"{prefix}.w_beta")
            check_choice(self.formulation, f"{prefix}.formulation", ("velocity", "force"))

    def __init__(self, config: TransmissionRatios.Config | None = None) -> None:
        self.config = TransmissionRatios.Config() if config is None else config
        self.config.validate()

    @property
    def weights(self) -> TaskMeasureWeights:
        return TaskMeasureWeights(self.config.w_alpha, self.config.w_beta)

    def build(self, setup: IngredientSetup) -> list:
        return [TaskMeasureCost(self.weights, self.config.formulation)]


@dataclass(frozen=True)
class JointVelocityWeight:
    """The piece of a :class:`JointVelocityRegulariser`: the diagonal of Q in ``qdot^T Q
    qdot`` [s^2/rad^2], one value or one per joint."""

    weight: float | np.ndarray


class JointVelocityRegulariser(Ingredient):
    """``qdot^T Q qdot``, Q diagonal: the joints' velocities cost, so that the redundancy
    the rows leave is resolved by the slowest motion (and the eta3 term moves the posture
    at a pace this weight sets)."""

    @dataclass
    class Config:
        weight: float | list[float] = 1000.0  # [s^2/rad^2] Q's diagonal

        def validate(self, prefix: str = "JointVelocityRegulariser.Config") -> None:
            values = self.weight if isinstance(self.weight, list) else [self.weight]
            if not values:
                raise ValueError(f"{prefix}.weight = []: must be one value or one per joint")
            for i, value in enumerate(values):
                where = f"{prefix}.weight[{i}]" if isinstance(self.weight, list) else (
                    f"{prefix}.weight"
                )  # fmt: skip
                check_positive(value, where)

    def __init__(self, config: JointVelocityRegulariser.Config | None = None) -> None:
        self.config = JointVelocityRegulariser.Config() if config is None else config
        self.config.validate()

    def build(self, setup: IngredientSetup) -> list:
        weight = self.config.weight
        if isinstance(weight, list):
            if len(weight) not in (1, setup.num_joints):
                raise ValueError(
                    f"JointVelocityRegulariser.Config.weight = {weight}: must be one value "
                    f"or {setup.num_joints} (one per joint of the chain)"
                )
            weight = np.asarray(weight, float)
        return [JointVelocityWeight(weight)]


# ------------------------------------------------------------------ the recipe
@dataclass
class BuiltRecipe:
    """A recipe built for one controller: the rows in the stack's order, the costs, Q's
    diagonal, and the pieces the controller reads itself.

    Attributes:
      rows: the row pieces, in order (the collision rows last).
      costs: the linear costs.
      joint_velocity_weight: Q's diagonal (a number or one per joint; 0: none).
      limits: the ``JointLimitRows`` (the command's clamp, the fallback's brake).
      collision: the ``CollisionRows`` (None: none).
      transmission: the ``TransmissionRatios`` ingredient (None: none), whose weights
        the status and the logged eta3 use.
    """

    rows: list[ConstraintRows]
    costs: list[LinearCost]
    joint_velocity_weight: float | np.ndarray
    limits: JointLimitRows
    collision: CollisionRows | None = None
    transmission: TransmissionRatios | None = field(default=None)


class Recipe:
    """The ingredients of the controller's QP, in order (Drake's
    ``DifferentialInverseKinematicsSystem.Recipe``). ``ControllerConfig.recipe()`` is the
    paper's; make your own with ``Recipe([...])`` or ``recipe.add(...)``, and pass it to
    ``AddTaskController(..., recipe=...)``.

    An entry is an :class:`Ingredient`, or a ``ConstraintRows`` / ``LinearCost`` of your
    own (module docstring). An entry that builds pieces once per controller
    (the built-in ingredients) may serve several controllers; a piece of your own put in
    the recipe as it is belongs to the one controller that binds it.
    """

    def __init__(self, ingredients: Iterable = ()) -> None:
        self._ingredients: list = []
        for ingredient in ingredients:
            self.add(ingredient)

    def add(self, ingredient) -> Recipe:
        """Appends ``ingredient``; returns the recipe (so that adds chain)."""
        if not callable(getattr(ingredient, "build", None)):
            raise TypeError(
                f"{ingredient!r} is not an ingredient: a recipe takes an Ingredient, a "
                "ConstraintRows or a LinearCost (each with a build(setup) method)"
            )
        self._ingredients.append(ingredient)
        return self

    @property
    def ingredients(self) -> tuple:
        return tuple(self._ingredients)

    def __len__(self) -> int:
        return len(self._ingredients)

    def __repr__(self) -> str:
        return f"Recipe({list(self._ingredients)!r})"

    def transmission(self) -> TransmissionRatios | None:
        """The recipe's (first) ``TransmissionRatios`` (None: none)."""
        for ingredient in self._ingredients:
            if isinstance(ingredient, TransmissionRatios):
                return ingredient
        return None

    def build(self, setup: IngredientSetup) -> BuiltRecipe:
        """The pieces of every ingredient for one controller (module docstring).

        Raises:
          ValueError: not exactly one ``JointLimits`` (``JointLimitRows``), more than one
            collision block, or an ingredient that builds something else than rows, a
            cost or a joint-velocity weight.
        """
        pieces: list = []
        tracked = False
        for ingredient in self._ingredients:
            tracked = tracked or isinstance(ingredient, TaskTracking)
            pieces.extend(ingredient.build(setup))
        if not tracked:
            pieces[:0] = TaskTracking().build(setup)
        return _sorted(pieces, self.transmission())


def _sorted(pieces: Sequence, transmission) -> BuiltRecipe:
    rows, costs, weights, collision = [], [], [], []
    for piece in pieces:
        if isinstance(piece, CollisionRows):
            collision.append(piece)
        elif isinstance(piece, ConstraintRows):
            rows.append(piece)
        elif isinstance(piece, JointVelocityWeight):
            weights.append(piece.weight)
        elif callable(getattr(piece, "linear_term", None)):
            costs.append(piece)
        else:
            raise ValueError(
                f"an ingredient built {piece!r}: a recipe's pieces are ConstraintRows, "
                "LinearCost or JointVelocityWeight"
            )
    limits = [p for p in rows if isinstance(p, JointLimitRows)]
    if len(limits) != 1:
        raise ValueError(
            f"a recipe needs exactly one JointLimits (the command is clamped into its "
            f"bounds), got {len(limits)}"
        )
    if len(collision) > 1:
        raise ValueError(f"a recipe takes one CollisionAvoidance, got {len(collision)}")
    if not weights:
        weight = 0.0
    elif len(weights) == 1:
        weight = weights[0]  # as given: the paper's Q to the bit
    else:
        weight = sum(np.asarray(w, float) for w in weights)
    return BuiltRecipe(
        rows + collision, costs, weight, limits[0], collision[0] if collision else None,
        transmission,
    )  # fmt: skip


def task_recipe(controller, task: Task) -> Recipe:
    """The recipe a controller on ``task`` is built with when it is given none:
    ``controller.recipe()`` (the paper's, from the ``controller`` section), its
    ``SingularRegionBound``'s slack weight the task's own
    (``task.singular_region_slack_weight``) where the task has one, and the
    ``CollisionAvoidance`` weight, which the paper puts above the bound's, scaled by as
    much as the bound's is raised (the order of the rows stays the paper's). The plate
    task has none: its recipe is the paper's, to the bit."""
    recipe = controller.recipe()
    weight = task.singular_region_slack_weight
    if weight is None:
        return recipe
    weight = float(weight)
    bound = next(i for i in recipe.ingredients if isinstance(i, SingularRegionBound))
    scale = max(1.0, weight / bound.config.slack_weight)
    ingredients = []
    for ingredient in recipe.ingredients:
        if ingredient is bound:
            ingredient = SingularRegionBound(dataclasses.replace(bound.config, slack_weight=weight))
        elif isinstance(ingredient, CollisionAvoidance):
            c = ingredient.config
            ingredient = CollisionAvoidance(
                dataclasses.replace(c, slack_weight=scale * c.slack_weight)
            )
        ingredients.append(ingredient)
    return Recipe(ingredients)
