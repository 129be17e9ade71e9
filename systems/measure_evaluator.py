"""Every measure of the paper, evaluated once per tick from the arm's positions and the
task's inputs, and published for the controller and the loggers.

Notation: W world, T tool tip, C the task frame (the plate task's contact frame: x_C
tangent, z_C plate normal; ``systems.tasks``).
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.containers import namedview
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from redres.systems.kinematics import ArmKinematics
from redres.systems.measure_point import resolve_measure_point
from redres.systems.measures import Formulation, TaskMeasureWeights
from redres.systems.task_state import ContactReference, TaskState, evaluate_task_state
from redres.systems.tasks import PlateTask, Task

__all__ = [
    "MEASURE_INDEX",
    "MEASURE_NAMES",
    "P_WT_COLUMNS",
    "MeasureEvaluator",
    "MeasuresView",
    "measure_vector",
]

#: The entries of the ``measures`` output, in order.
MEASURE_NAMES = (
    "eta0",  # manipulability sqrt(det(J J^T))
    "eta1_norm",  # tracking error |p_WT - p_WC| [m]
    "eta2",  # orientation z_T . z_C
    "alpha_x",  # translational velocity transmission ratio along x_C [m/rad]
    "beta_z",  # rotational velocity transmission ratio about z_C [1]
    "gamma_x",  # translational force transmission ratio along x_C
    "gamma_z",  # rotational force (moment) transmission ratio about z_C
    "cos_phi",  # cosine of the minimal principal angle between row spaces of J_t, J_w
    "w_beta_over_w_alpha",  # the computed weight ratio 1 - cos(phi) (what method 2 uses)
    "eta3",  # the task measure with the run's weights and formulation
    "p_WT_x",  # the tool tip's position in W [m]
    "p_WT_y",
    "p_WT_z",
)
#: The one name -> index map of the measures vector.
MEASURE_INDEX: dict[str, int] = {name: i for i, name in enumerate(MEASURE_NAMES)}
#: The measures vector by name: ``MeasuresView(measures).eta0`` (Drake's namedview).
MeasuresView = namedview("MeasuresView", MEASURE_NAMES)
#: The tool tip's position p_WT [m] in the measures vector.
P_WT_COLUMNS = slice(MEASURE_INDEX["p_WT_x"], MEASURE_INDEX["p_WT_z"] + 1)


def measure_vector(
    state: TaskState, weights: TaskMeasureWeights, formulation: Formulation
) -> np.ndarray:
    """The MEASURE_NAMES vector of ``state``, eta3 with ``weights``."""
    tm = state.measures
    cos_phi = tm.cos_phi
    # Scalar arithmetic on Python floats, one conversion at the end (this runs every
    # tick; numpy calls on 3-vectors cost more than the arithmetic).
    x, y, z = state.kinematics.p_WT.tolist()
    cx, cy, cz = state.reference.p_WC.tolist()
    dx, dy, dz = x - cx, y - cy, z - cz  # eta1 [m]
    eta3 = tm.eta3(weights.w_alpha, weights.w_beta_at(cos_phi), formulation)
    return np.array(
        (tm.eta0, math.sqrt(dx * dx + dy * dy + dz * dz), tm.eta2, tm.alpha_x, tm.beta_z,
         tm.gamma_x, tm.gamma_z, cos_phi, 1.0 - cos_phi, eta3, x, y, z)
    )  # fmt: skip


class MeasureEvaluator(LeafSystem):
    """Evaluates, once per tick, the kinematics, every measure and every gradient.

    .. pydrake_system::

        name: MeasureEvaluator
        input_ports:
        - position
        - reference
        output_ports:
        - task_state
        - measures

    ``position``: joint positions q [rad] -- the chain's (n), or with ``whole_plant`` the
    plant's whole q (``plant.num_positions()``), of which the chain's are read at
    ``kin.position_indices``. The task's inputs (``task.inputs``; the default
    ``PlateTask``'s: ``reference`` (15), the contact reference,
    ``ContactReference.to_vector``). ``task_state``: a ``TaskState`` (abstract value) --
    kinematics, measures with gradients, the task frame (``reference``), the task's
    ``target``, the plant's whole q (``positions``, with ``whole_plant``) -- which the QP
    controller reads. ``measures``: the MEASURE_NAMES vector (``MeasuresView`` reads it
    by name), for logging and plots. Both outputs are computed from one evaluation,
    which Drake caches per tick.

    ``eta3`` in ``measures`` uses ``w_alpha`` and ``w_beta`` (None: the computed weight,
    as method 2 does) in the given formulation; a diagram passes its controller's
    ``ControllerConfig.measure_weights()``, the one rule the QP uses too.

    ``measure_point``: ``"tool"`` (the default), the measures' J_t at the tool tip; or a
    frame of the model, at whose origin the measures (and their gradients) are taken
    (``systems.measure_point``); the kinematics, hence tracking, stay the tool's.
    """

    def __init__(
        self,
        kin: ArmKinematics,
        w_alpha: float = 200.0,
        w_beta: float | None = None,
        formulation: Formulation = "velocity",
        measure_point: str = "tool",
        task: Task | None = None,
        whole_plant: bool = False,
    ) -> None:
        super().__init__()
        self._chain = kin.chain
        self._point = resolve_measure_point(kin, measure_point)
        self._weights = TaskMeasureWeights(
            float(w_alpha), None if w_beta is None else float(w_beta)
        )
        self._formulation = formulation
        n = kin.num_joints
        self.num_joints = n
        self.task = PlateTask() if task is None else task
        self._whole_plant = bool(whole_plant)
        size = kin.plant.num_positions() if whole_plant else n
        self._gather = None  # the plant's q is the chain's: nothing to pick
        if whole_plant and not np.array_equal(kin.position_indices, np.arange(size)):
            self._gather = kin.position_indices
        self._position_port = self.DeclareVectorInputPort("position", size)
        self._read_task = self.task.declare_inputs(self)
        reference = ContactReference(np.zeros(3), np.zeros(3), np.eye(3))
        model = evaluate_task_state(self._chain, np.zeros(n), reference)
        self._state_port = self.DeclareAbstractOutputPort(
            "task_state", lambda: AbstractValue.Make(model), self._calc_task_state
        )
        self.DeclareVectorOutputPort("measures", len(MEASURE_NAMES), self._calc_measures)

    def _calc_task_state(self, context: Context, output: AbstractValue) -> None:
        reference, target = self._read_task(context)
        positions = self._position_port.Eval(context)
        q = positions if self._gather is None else positions[self._gather]
        state = evaluate_task_state(self._chain, q, reference, self._point)
        state.target = target
        if self._whole_plant:
            state.positions = positions
        output.set_value(state)

    def _calc_measures(self, context: Context, output: BasicVector) -> None:
        state = self._state_port.Eval(context)
        output.SetFromVector(measure_vector(state, self._weights, self._formulation))
