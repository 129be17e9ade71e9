"""A pose task's inputs from a trajectory: Drake's ``PiecewisePose`` (or any trajectory
of poses with ``GetPose`` and ``GetVelocity``), sampled at the Context's time.

Notation (Drake monogram, SI units): W world, Td the desired pose of the tool frame T.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.math import SpatialVelocity
from pydrake.systems.framework import Context, LeafSystem

__all__ = ["PoseTrajectorySource"]


class PoseTrajectorySource(LeafSystem):
    """The desired pose and spatial velocity of a trajectory at the Context's time: the
    inputs of a ``systems.tasks.PoseTask`` (``AddTaskController(task=PoseTask())``).

    .. pydrake_system::

        name: PoseTrajectorySource
        output_ports:
        - desired_pose
        - desired_velocity

    ``desired_pose``: ``X_WTd`` (an abstract ``RigidTransform``), ``trajectory.GetPose(t)``.
    ``desired_velocity``: ``V_WTd`` (an abstract ``SpatialVelocity`` in W: ``[w; v]`` [rad/s;
    m/s]), ``trajectory.GetVelocity(t)``. Before the trajectory's start and after its end,
    the pose held at its ends and the velocity zero (a target at rest), as Drake's
    ``PiecewisePose`` holds its pose.
    """

    def __init__(self, trajectory) -> None:
        super().__init__()
        self._trajectory = trajectory
        self._start = float(trajectory.start_time())
        self._end = float(trajectory.end_time())
        self.DeclareAbstractOutputPort(
            "desired_pose", lambda: AbstractValue.Make(RigidTransform()), self._calc_pose
        )
        self.DeclareAbstractOutputPort(
            "desired_velocity",
            lambda: AbstractValue.Make(SpatialVelocity.Zero()),
            self._calc_velocity,
        )

    @property
    def trajectory(self):
        return self._trajectory

    def _calc_pose(self, context: Context, output: AbstractValue) -> None:
        t = min(max(context.get_time(), self._start), self._end)
        output.set_value(self._trajectory.GetPose(t))

    def _calc_velocity(self, context: Context, output: AbstractValue) -> None:
        t = context.get_time()
        if not self._start <= t <= self._end:
            output.set_value(SpatialVelocity.Zero())
            return
        V = np.asarray(self._trajectory.GetVelocity(t), dtype=float).reshape(-1)
        output.set_value(SpatialVelocity(V[:3], V[3:]))
