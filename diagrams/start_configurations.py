"""Start configurations: the tool tip on the curve's start, solved with Drake's IK.

Notation: W world, E end-effector frame, T tool tip (``X_ET``), C contact frame at the
curve's start (``z_C`` the plate normal). Positions [m], angles [rad]; eta0 [1] is the
manipulability ``sqrt(det(J J^T))`` of the tool-tip Jacobian.

Three ways to a start posture, each an ``InverseKinematics`` program with the tool tip
on ``p_WC(0)`` (within 1e-6 m), z_T within a tilt of ``z_C`` and the joints inside their
limits (by a margin):

  * :func:`solve_start_configuration` -- the nearest to a nominal posture;
  * :func:`solve_least_singular_start` -- eta0 maximised from several seeds, the
    best kept (``arm.initial_positions: auto``);
  * :func:`solve_start_with_eta0` -- eta0 held at a value, the nearest to a posture
    (``arm.start_eta0``).

eta0 enters the programs as a constraint or a cost evaluated by ``ArmKinematics`` and
``measures.manipulability_gradient`` (analytic), so the solver sees exact gradients.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.math import RigidTransform
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from redres.systems import measures
from redres.systems.kinematics import ArmKinematics

__all__ = [
    "EtaStart",
    "random_start_configurations",
    "solve_least_singular_start",
    "solve_start_configuration",
    "solve_start_with_eta0",
]


def _eta0_function(kin: ArmKinematics, sign: float = 1.0):
    """``q -> [sign * eta0(q)]`` for a MathematicalProgram, on floats or AutoDiffXd."""

    def f(q: np.ndarray) -> np.ndarray:
        if q.dtype != object:
            return np.array([sign * measures.manipulability(kin.evaluate(q).J)])
        r = kin.evaluate(np.asarray(ExtractValue(q), dtype=float).ravel())
        value = measures.manipulability(r.J)
        gradient = measures.manipulability_gradient(r.J, r.H) @ ExtractGradient(q)
        return np.array([AutoDiffXd(sign * value, sign * gradient)])

    return f


def _wrap_continuous(kin: ArmKinematics, q: np.ndarray, near: np.ndarray) -> np.ndarray:
    """``q`` [rad] with each continuous joint turned by whole turns to within pi of
    ``near`` (the pose is the same)."""
    q = np.array(q, dtype=float)
    free = ~np.isfinite(kin.position_lower_limits) & ~np.isfinite(kin.position_upper_limits)
    q[free] -= 2 * np.pi * np.round((q[free] - near[free]) / (2 * np.pi))
    return q


def seed_box(kin: ArmKinematics) -> tuple[np.ndarray, np.ndarray]:
    """Where random seeds are drawn [rad]: the limits, continuous joints in [-pi, pi]."""
    lower = np.where(np.isfinite(kin.position_lower_limits), kin.position_lower_limits, -np.pi)
    upper = np.where(np.isfinite(kin.position_upper_limits), kin.position_upper_limits, np.pi)
    return lower, upper


def solve_start_configuration(
    kin: ArmKinematics,
    p_WC: np.ndarray,
    z_C: np.ndarray,
    q_seed: np.ndarray,
    q_nominal: np.ndarray | None = None,
    max_tilt: float = np.deg2rad(5.0),
    position_tolerance: float = 1e-6,
    limit_margin: float = 0.05,
    eta0: float | None = None,
    eta0_tolerance: float = 1e-3,
    maximize_eta0: bool = False,
    orientation: bool = True,
) -> tuple[np.ndarray, bool]:
    """Joint positions [rad] that put T at ``p_WC`` [m] with z_T within ``max_tilt``
    [rad] of ``z_C``, inside the joint limits by ``limit_margin`` [rad], as near
    ``q_nominal`` (default: the seed) as possible. Continuous joints are returned
    within pi of their nominal position (the same pose).

    With ``eta0``, eta0(q) is held within ``eta0_tolerance`` of it (the program's band
    is 100 times narrower). With ``maximize_eta0``, eta0 is maximised instead of the distance
    minimised (a 1e-4 weighted distance to the nominal posture keeps the program well
    posed). ``orientation=False`` drops the tilt constraint (to diagnose a failure).

    Returns ``(q, success)``; ``success`` is False when the solver found no such q.
    The kinematics' plant must hold only the arm.
    """
    plant = kin.plant
    if plant.num_positions() != kin.num_joints:
        raise ValueError("solve_start_configuration needs a plant holding only the arm")
    p_WC = np.asarray(p_WC, dtype=float)
    ik = InverseKinematics(plant, with_joint_limits=False)
    q = ik.q()
    _add_tool_constraints(ik, kin, p_WC, z_C, position_tolerance, max_tilt if orientation else None)
    lower = kin.position_lower_limits + limit_margin
    upper = kin.position_upper_limits - limit_margin
    prog = ik.get_mutable_prog()
    prog.AddBoundingBoxConstraint(lower, upper, q)
    nominal = np.asarray(q_seed if q_nominal is None else q_nominal, dtype=float)
    if eta0 is not None:
        band = 0.01 * eta0_tolerance
        prog.AddConstraint(_eta0_function(kin), [eta0 - band], [eta0 + band], q)
    if maximize_eta0:
        prog.AddCost(lambda x: _eta0_function(kin, -1.0)(x)[0], q)
        prog.AddQuadraticErrorCost(1e-4 * np.eye(kin.num_joints), nominal, q)
    else:
        prog.AddQuadraticErrorCost(np.eye(kin.num_joints), nominal, q)
    prog.SetInitialGuess(q, np.clip(np.asarray(q_seed, dtype=float), lower, upper))
    result = Solve(prog)
    q_sol = _wrap_continuous(kin, result.GetSolution(q), nominal)
    ok = bool(result.is_success()) and bool(np.all(np.isfinite(q_sol)))
    # Checked independently of the solver's own tolerances.
    ok = ok and _meets(
        kin, q_sol, p_WC, z_C, 10 * position_tolerance, max_tilt if orientation else None
    )
    if ok and eta0 is not None:
        ok = abs(measures.manipulability(kin.evaluate(q_sol).J) - eta0) <= eta0_tolerance
    return q_sol, bool(ok)


def _add_tool_constraints(ik, kin, p_WC, z_C, position_tolerance, max_tilt) -> None:
    """T within ``position_tolerance`` [m] of ``p_WC``; with ``max_tilt`` [rad] (None:
    free), z_T within it of ``z_C``."""
    X_ET: RigidTransform = kin.X_ET
    frame_E = kin.end_effector_frame
    W = kin.plant.world_frame()
    ik.AddPositionConstraint(
        frame_E, X_ET.translation(), W, p_WC - position_tolerance, p_WC + position_tolerance
    )
    if max_tilt is not None:
        ik.AddAngleBetweenVectorsConstraint(
            W, np.asarray(z_C, float), frame_E, X_ET.rotation().matrix()[:, 2], 0.0, max_tilt
        )


def _meets(kin, q, p_WC, z_C, position_tolerance, max_tilt) -> bool:
    """Whether ``q`` [rad] puts T within ``position_tolerance`` [m] of ``p_WC``, z_T
    within ``max_tilt`` [rad] of ``z_C`` (None: not checked), inside the limits."""
    X_WT = kin.tool_pose(q)
    tilt = np.arccos(np.clip(X_WT.rotation().matrix()[:, 2] @ z_C, -1, 1))
    return bool(
        np.linalg.norm(X_WT.translation() - p_WC) <= position_tolerance
        and (max_tilt is None or tilt <= max_tilt + 1e-6)
        and kin.within_limits(q, tolerance=1e-9)
    )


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
    lower, upper = seed_box(kin)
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


@dataclass
class EtaStart:
    """A solved start posture.

    Attributes:
      q: joint positions [rad] (None when none was found).
      eta0: its manipulability [1] (the best found when ``q`` is None, else nan).
      tried: seeds tried.
      solved: seeds from which a posture satisfying every constraint was found.
      failure: when ``q`` is None, what failed, in words.
    """

    q: np.ndarray | None
    eta0: float
    tried: int
    solved: int
    failure: str = ""


def _diagnose(kin, p_WC, z_C, seeds, max_tilt) -> str:
    """Why no start posture was found: the position alone, or with the orientation."""
    for q_seed in seeds:
        _, ok = solve_start_configuration(kin, p_WC, z_C, q_seed, orientation=False)
        if ok:
            return (
                f"the tool tip reaches p_WC(0) but z_T cannot be within "
                f"{np.rad2deg(max_tilt):.3g} deg of the plate normal there"
            )
    return "the tool tip cannot reach p_WC(0) inside the joint limits (out of reach?)"


def solve_least_singular_start(
    kin: ArmKinematics,
    p_WC: np.ndarray,
    z_C: np.ndarray,
    max_tilt: float,
    num_seeds: int = 16,
    seed: int = 0,
) -> EtaStart:
    """The start posture of largest eta0 found from ``num_seeds`` random seeds (numpy
    ``seed``) and the all-zero posture clipped into the limits: from each, a posture
    nearest the seed, then eta0 maximised from it (both with T on ``p_WC`` [m], z_T
    within ``max_tilt`` [rad] of ``z_C``, inside the joint limits by 0.05 rad)."""
    rng = np.random.default_rng(seed)
    lower, upper = seed_box(kin)
    seeds = [np.clip(np.zeros(kin.num_joints), lower, upper)]
    seeds += [rng.uniform(lower, upper) for _ in range(num_seeds)]
    best, best_eta0, solved = None, -np.inf, 0
    for q_seed in seeds:
        q, ok = solve_start_configuration(kin, p_WC, z_C, q_seed, max_tilt=max_tilt)
        if not ok:
            continue
        solved += 1
        q_up, ok_up = solve_start_configuration(
            kin, p_WC, z_C, q, max_tilt=max_tilt, maximize_eta0=True
        )
        for candidate, good in ((q, True), (q_up, ok_up)):
            value = measures.manipulability(kin.evaluate(candidate).J) if good else -np.inf
            if value > best_eta0:
                best, best_eta0 = candidate, value
    if best is None:
        return EtaStart(None, np.nan, len(seeds), 0, _diagnose(kin, p_WC, z_C, seeds, max_tilt))
    best = _wrap_continuous(kin, best, np.zeros(kin.num_joints))
    return EtaStart(best, float(best_eta0), len(seeds), solved)


def solve_start_with_eta0(
    kin: ArmKinematics,
    p_WC: np.ndarray,
    z_C: np.ndarray,
    q_near: np.ndarray,
    eta0: float,
    max_tilt: float,
    tolerance: float = 1e-3,
    num_seeds: int = 8,
    seed: int = 0,
) -> EtaStart:
    """The start posture nearest ``q_near`` [rad] with ``|eta0(q) - eta0| <= tolerance``
    (T on ``p_WC`` [m], z_T within ``max_tilt`` [rad] of ``z_C``, inside the limits):
    from ``q_near`` first, then from random seeds (numpy ``seed``) if that fails."""
    q_near = np.asarray(q_near, dtype=float)
    rng = np.random.default_rng(seed)
    lower, upper = seed_box(kin)
    seeds = [np.clip(q_near, lower, upper)] + [rng.uniform(lower, upper) for _ in range(num_seeds)]
    for tried, q_seed in enumerate(seeds, start=1):
        q, ok = solve_start_configuration(
            kin,
            p_WC,
            z_C,
            q_seed,
            q_nominal=q_near,
            max_tilt=max_tilt,
            eta0=eta0,
            eta0_tolerance=tolerance,
        )
        if ok:
            return EtaStart(q, float(measures.manipulability(kin.evaluate(q).J)), tried, 1)
    reach = solve_least_singular_start(kin, p_WC, z_C, max_tilt, num_seeds=num_seeds, seed=seed)
    if reach.q is None:
        return EtaStart(None, np.nan, len(seeds), 0, reach.failure)
    return EtaStart(
        None,
        reach.eta0,
        len(seeds),
        0,
        f"no posture with eta0 = {eta0:g} (within {tolerance:g}) was found; the largest "
        f"eta0 found with the tool there is {reach.eta0:.4g}",
    )
