"""The ``controller`` section of a run, which picks our QP or a peer
(:class:`RunControllerConfig`), and the peers' own sections, ``controller.diffik_system``
and ``controller.pink``: Drake's ``DifferentialInverseKinematicsSystem``
(``systems.peers.diffik_system``) and pink (``systems.peers.pink``). Their own module,
so that a run's configuration can hold them without importing the controllers (nor
pink).

Each peer takes, beside its own section, what every method shares from the
``controller`` section: ``k1``, ``feedforward``, ``control_rate``,
``position_limit_margin`` and ``velocity_limit_scale`` (DiffIK also the rate limits).
"""

# No "from __future__ import annotations": pydrake.common.yaml reads the fields' types.
from dataclasses import dataclass, field

from redres.systems.checks import check_nonnegative, check_positive, check_range, check_vector
from redres.systems.qp_controller import ControllerConfig

__all__ = [
    "METHODS",
    "PEER_METHODS",
    "DiffIkSystemParameters",
    "PinkParameters",
    "RunControllerConfig",
]

#: The peers a run's ``controller.method`` may name: Drake's differential IK
#: (``DoDifferentialInverseKinematics``, ``systems.peers.diffik``), Drake's
#: ``DifferentialInverseKinematicsSystem`` and pink.
PEER_METHODS = ("diffik", "diffik_system", "pink")
#: Every method of a run: the paper's three (our QP) and the peers.
METHODS = (*ControllerConfig.METHODS, *PEER_METHODS)


@dataclass
class DiffIkSystemParameters:
    """The ``controller.diffik_system`` section: what Drake's system needs beyond the
    controller section's ``k1``, ``feedforward``, ``control_rate``,
    ``position_limit_margin`` and ``velocity_limit_scale`` (shared by every method)."""

    # G of the LeastSquaresCost: Drake's docs advise ~100x the centering cost.
    cartesian_qp_weight: float = 100.0
    # [1/s] K of the JointCenteringCost: the null-space motion back to the start posture
    # with a 1 s time constant (Drake's default gain).
    posture_gain: float = 1.0
    # [rad] beyond this distance from a position limit the velocity bound is the
    # model's (Drake's default); nearer, attenuated to zero at position_limit_margin.
    influence_margin: float = 0.1
    # Leave the rotation about the plate normal free (mask [1, 1, 0, 1, 1, 1] in the
    # task frame); False tracks all six components (the rotation about z_C held at 0).
    free_rotation_about_normal: bool = True
    # [rad/s x 3, m/s x 3] |J v| bounds of a CartesianVelocityLimitConstraint, order
    # [wx, wy, wz, vx, vy, vz] in the task frame; empty: no such constraint.
    cartesian_velocity_limit: list[float] = field(default_factory=list)

    def validate(self, prefix: str = "controller.diffik_system") -> None:
        """Raises ValueError naming the first field out of range."""
        check_positive(self.cartesian_qp_weight, f"{prefix}.cartesian_qp_weight")
        check_nonnegative(self.posture_gain, f"{prefix}.posture_gain")
        check_positive(self.influence_margin, f"{prefix}.influence_margin")
        if not isinstance(self.free_rotation_about_normal, bool):
            raise ValueError(
                f"{prefix}.free_rotation_about_normal = {self.free_rotation_about_normal!r}: "
                "must be true or false"
            )
        if self.cartesian_velocity_limit:
            check_vector(self.cartesian_velocity_limit, 6, f"{prefix}.cartesian_velocity_limit")
            for i, value in enumerate(self.cartesian_velocity_limit):
                check_nonnegative(value, f"{prefix}.cartesian_velocity_limit[{i}]")

    def check_against(self, controller, prefix: str) -> None:
        """Drake requires influence_margin > min_margin (= position_limit_margin)."""
        if not self.influence_margin > controller.position_limit_margin:
            raise ValueError(
                f"{prefix}.influence_margin = {self.influence_margin}: must be > "
                f"controller.position_limit_margin = {controller.position_limit_margin}"
            )


@dataclass
class PinkParameters:
    """The ``controller.pink`` section: what pink needs beyond the controller section's
    ``k1``, ``feedforward``, ``control_rate``, ``position_limit_margin`` and
    ``velocity_limit_scale`` (shared by every method)."""

    position_cost: float = 1.0  # [cost/m] FrameTask (pink's examples)
    # [cost/rad] FrameTask about x_T and y_T; about z_T it is 0 (free), unless
    # free_rotation_about_z is false.
    orientation_cost: float = 1.0
    free_rotation_about_z: bool = True
    posture_cost: float = 1e-3  # [cost/rad] PostureTask (pink's examples)
    posture_gain: float = 1.0  # [1/s] the pull to the start posture: a 1 s time constant
    config_limit_gain: float = 0.5  # pink's ConfigurationLimit gain, in (0, 1]
    solver: str = "daqp"  # any qpsolvers solver installed
    damping: float = 1e-12  # pink's Tikhonov damping
    # With obstacles (and controller.collision.enabled): pink's SelfCollisionBarrier on
    # the arm-obstacle pairs (systems.peers.obstacles.PinkObstacles). Its gain [1/s]: the
    # barrier lets a pair close in at gain h / (1 + |h|) (h = d - safety_distance) and
    # pushes it back at that rate inside; it has no term for the obstacle's own motion,
    # so at pink's default 1.0 the demo's moving ball runs into the elbow (with fallback
    # ticks); 1/dt at 200 Hz makes it one step ahead, as Drake's CollisionConstraint (the
    # obstacles how-to gives the demo's figures).
    barrier_gain: float = 200.0
    # The barrier's "safe backup displacement" cost (pink's default 1.0) pulls against
    # the FrameTask (cost 1): the tool leaves the curve on the demo by centimetres; 0:
    # by micrometres.
    barrier_safe_displacement_gain: float = 0.0

    def validate(self, prefix: str = "controller.pink") -> None:
        """Raises ValueError naming the first field out of range."""
        check_positive(self.position_cost, f"{prefix}.position_cost")
        check_positive(self.orientation_cost, f"{prefix}.orientation_cost")
        check_positive(self.posture_cost, f"{prefix}.posture_cost")
        check_positive(self.posture_gain, f"{prefix}.posture_gain")
        check_range(self.config_limit_gain, f"{prefix}.config_limit_gain", 0.0, 1.0, True)
        check_positive(self.damping, f"{prefix}.damping")
        check_positive(self.barrier_gain, f"{prefix}.barrier_gain")
        check_nonnegative(
            self.barrier_safe_displacement_gain, f"{prefix}.barrier_safe_displacement_gain"
        )
        if not isinstance(self.free_rotation_about_z, bool):
            raise ValueError(
                f"{prefix}.free_rotation_about_z = {self.free_rotation_about_z!r}: "
                "must be true or false"
            )
        import qpsolvers

        if self.solver not in qpsolvers.available_solvers:
            raise ValueError(
                f"{prefix}.solver = {self.solver!r}: not installed; available: "
                + ", ".join(qpsolvers.available_solvers)
            )


@dataclass
class RunControllerConfig(ControllerConfig):
    """The ``controller`` section of a run (``diagrams.config.Config.controller``): the
    QP's section (``ControllerConfig``, every key as it is) whose ``method`` may also name
    a peer (``PEER_METHODS``), and the peers' own sections, read only by their method. A
    run's builder gives methods 0, 1 and 2 to ``AddTaskController`` and a peer to
    ``systems.peers.AddPeerController``."""

    # 0: constraints only; 1: + eta3, w_beta fixed; 2: + eta3, w_beta computed; "diffik":
    # Drake's DoDifferentialInverseKinematics on the same task (systems.peers.diffik: z_T
    # held on z_C with the rotation about z_C free; it uses k1, feedforward, the control
    # rate and the joint limits of this section, nothing else); "diffik_system": Drake's
    # DifferentialInverseKinematicsSystem; "pink": pink on Pinocchio (the peers extra).
    method: int | str = 2
    # The peers' own sections (systems.peers.parameters), read only by their method.
    diffik_system: DiffIkSystemParameters = field(default_factory=DiffIkSystemParameters)
    pink: PinkParameters = field(default_factory=PinkParameters)

    METHODS = METHODS

    @property
    def is_peer(self) -> bool:
        """The method names a peer, not our QP."""
        return self.method in PEER_METHODS

    def validate(self, prefix: str = "controller") -> None:
        """Raises ValueError naming the first field out of range: the QP's section, then
        what the peer of ``method`` takes (DiffIK's acceleration and jerk limits are its
        own; Drake's system and pink take none)."""
        super().validate(prefix)
        for name in ("joint_acceleration_limit", "joint_jerk_limit"):
            if getattr(self, name) is not None and self.method in ("diffik_system", "pink"):
                raise ValueError(
                    f"{prefix}.{name} = {getattr(self, name)!r}: method {self.method!r} does "
                    "not take joint acceleration or jerk limits; set it to null, or use "
                    "method 0, 1, 2 or 'diffik'"
                )
        if self.method == "diffik_system":
            self.diffik_system.validate(f"{prefix}.diffik_system")
            self.diffik_system.check_against(self, f"{prefix}.diffik_system")
        if self.method == "pink":  # pink's section names a solver: checked when used
            self.pink.validate(f"{prefix}.pink")
