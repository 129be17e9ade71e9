"""Start configurations: the tool tip on the curve's start, solved with Drake's IK.

Notation: W world, E end-effector frame, T tool tip (``X_ET``), C contact frame.
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from redres.systems.kinematics import ArmKinematics

__all__ = ["random_start_configurations", "solve_start_configuration"]


def solve_start_configuration(
    kin: ArmKinematics,
    p_WC: np.ndarray,
    z_C: np.ndarray,
    q_seed: np.ndarray,
    q_nominal: np.ndarray | None = None,
    max_tilt: float = np.deg2rad(5.0),
    position_tolerance: float = 1e-6,
    limit_margin: float = 0.05,
) -> tuple[np.ndarray, bool]:
    """Joint positions [rad] that put T at ``p_WC`` [m] with z_T within ``max_tilt``
    [rad] of ``z_C``, inside the joint limits by ``limit_margin`` [rad], as near
    ``q_nominal`` (default: the seed) as possible.

    Returns ``(q, success)``; ``success`` is False when the solver found no such q.
    The kinematics' plant must hold only the arm.
    """
    plant = kin.plant
    if plant.num_positions() != kin.num_joints:
        raise ValueError("solve_start_configuration needs a plant holding only the arm")
    ik = InverseKinematics(plant, with_joint_limits=False)
    q = ik.q()
    X_ET: RigidTransform = kin.X_ET
    frame_E = kin.end_effector_frame
    W = plant.world_frame()
    p_WC = np.asarray(p_WC, dtype=float)
    ik.AddPositionConstraint(
        frame_E, X_ET.translation(), W, p_WC - position_tolerance, p_WC + position_tolerance
    )
    ik.AddAngleBetweenVectorsConstraint(
        W, np.asarray(z_C, float), frame_E, X_ET.rotation().matrix()[:, 2], 0.0, max_tilt
    )
    lower = kin.position_lower_limits + limit_margin
    upper = kin.position_upper_limits - limit_margin
    prog = ik.get_mutable_prog()
    prog.AddBoundingBoxConstraint(lower, upper, q)
    nominal = np.asarray(q_seed if q_nominal is None else q_nominal, dtype=float)
    prog.AddQuadraticErrorCost(np.eye(kin.num_joints), nominal, q)
    seed = np.clip(np.asarray(q_seed, dtype=float), lower, upper)
    prog.SetInitialGuess(q, seed)
    result = Solve(prog)
    q_sol = result.GetSolution(q)
    ok = bool(result.is_success()) and bool(np.all(np.isfinite(q_sol)))
    if ok:  # check independently of the solver's own tolerances
        X_WT = kin.tool_pose(q_sol)
        tilt = np.arccos(np.clip(X_WT.rotation().matrix()[:, 2] @ z_C, -1, 1))
        ok = (
            np.linalg.norm(X_WT.translation() - p_WC) <= 10 * position_tolerance
            and tilt <= max_tilt + 1e-6
            and kin.within_limits(q_sol, tolerance=1e-9)
        )
    return q_sol, ok


def random_start_configurations(
    kin: ArmKinematics,
    p_WC: np.ndarray,
    z_C: np.ndarray,
    count: int,
    seed: int,
    max_tilt: float = np.deg2rad(10.0),
    max_attempts_per_start: int = 50,
) -> list[np.ndarray]:
    """``count`` different start configurations, each from a random seed within the
    limits (continuous joints in [-pi, pi]); repeatable for a given ``seed``."""
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(kin.position_lower_limits), kin.position_lower_limits, -np.pi)
    upper = np.where(np.isfinite(kin.position_upper_limits), kin.position_upper_limits, np.pi)
    starts: list[np.ndarray] = []
    attempts = 0
    while len(starts) < count:
        if attempts >= count * max_attempts_per_start:
            raise RuntimeError(
                f"found only {len(starts)} of {count} start configurations in {attempts} tries"
            )
        attempts += 1
        q_seed = rng.uniform(lower, upper)
        q, ok = solve_start_configuration(kin, p_WC, z_C, q_seed, max_tilt=max_tilt)
        if ok:
            starts.append(q)
    return starts
