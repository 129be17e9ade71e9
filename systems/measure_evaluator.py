"""Every measure of the paper, evaluated from the arm's positions and the reference.

Notation: W world, T tool tip, C contact frame (x_C tangent, z_C plate normal).
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, Context, LeafSystem

from systems.kinematics import ArmKinematics
from systems.measures import MeasureCache, computed_weight

__all__ = ["MEASURE_NAMES", "MeasureEvaluator", "evaluate_measure_vector"]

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
)


def evaluate_measure_vector(
    cache: MeasureCache,
    q: np.ndarray,
    p_WC: np.ndarray,
    R_WC: np.ndarray,
    w_alpha: float,
    w_beta: float | None,
    formulation: str,
) -> tuple[np.ndarray, np.ndarray]:
    """``(measures, p_WT)``: the MEASURE_NAMES vector and the tool position [m].

    ``w_beta`` None means the computed weight ``(1 - cos(phi)) w_alpha``.
    """
    r, tm = cache.get(q, R_WC)
    ratio = 1.0 - tm.cos_phi
    wb = computed_weight(w_alpha, tm.cos_phi) if w_beta is None else w_beta
    d = r.p_WT - p_WC
    values = np.array(
        [
            tm.eta0,
            np.sqrt(d @ d),
            tm.eta2,
            tm.alpha_x,
            tm.beta_z,
            tm.gamma_x,
            tm.gamma_z,
            tm.cos_phi,
            ratio,
            tm.eta3(w_alpha, wb, formulation),
        ]
    )
    return values, r.p_WT


class MeasureEvaluator(LeafSystem):
    """Evaluates the measures for logging and plots (no state).

    .. pydrake_system::

        name: MeasureEvaluator
        input_ports:
        - position
        - p_WC
        - R_WC
        output_ports:
        - measures
        - p_WT

    ``position``: joint positions q [rad]. ``p_WC`` [m] and ``R_WC`` (its columns
    stacked, 9) as the LissajousReference gives them. ``measures``: see MEASURE_NAMES.
    ``p_WT``: the tool tip's position in W [m].

    ``eta3`` uses ``w_alpha`` and ``w_beta`` (None: the computed weight, as method 2).
    ``measure_cache``: share one with the diagram's TaskQpController, so that each tick's
    measures are computed once (see ``systems.measures.MeasureCache``).
    """

    def __init__(
        self,
        kin: ArmKinematics,
        w_alpha: float = 200.0,
        w_beta: float | None = None,
        formulation: str = "velocity",
        measure_cache: MeasureCache | None = None,
    ) -> None:
        super().__init__()
        self._cache = MeasureCache(kin) if measure_cache is None else measure_cache
        self._w_alpha = w_alpha
        self._w_beta = w_beta
        self._formulation = formulation
        n = kin.num_joints
        self._position_port = self.DeclareVectorInputPort("position", n)
        self._p_WC_port = self.DeclareVectorInputPort("p_WC", 3)
        self._R_WC_port = self.DeclareVectorInputPort("R_WC", 9)
        self.DeclareVectorOutputPort("measures", len(MEASURE_NAMES), self._calc_measures)
        self.DeclareVectorOutputPort("p_WT", 3, self._calc_p_WT)

    def _evaluate(self, context: Context) -> tuple[np.ndarray, np.ndarray]:
        q = self._position_port.Eval(context)
        p_WC = self._p_WC_port.Eval(context)
        R_WC = np.reshape(self._R_WC_port.Eval(context), (3, 3), order="F")
        return evaluate_measure_vector(
            self._cache, q, p_WC, R_WC, self._w_alpha, self._w_beta, self._formulation
        )

    def _calc_measures(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(self._evaluate(context)[0])

    def _calc_p_WT(self, context: Context, output: BasicVector) -> None:
        q = self._position_port.Eval(context)
        R_WC = np.reshape(self._R_WC_port.Eval(context), (3, 3), order="F")
        output.SetFromVector(self._cache.get(q, R_WC)[0].p_WT)
