"""The robot on the LCM bus: Drake's Panda driver interface (drake-franka-driver's
``lcmt_panda_status`` in, ``lcmt_panda_command`` out, velocity mode).

* ``AddPandaOnBus`` -- the arm of ``redres drive``: ``LcmInterfaceSystem``, an
  ``LcmSubscriberSystem`` of ``hardware.status_channel`` into Drake's
  ``PandaStatusReceiver`` (the measured q [rad] and qdot [rad/s]), the commanded
  velocity [rad/s] into ``PandaCommandSender`` (``PandaControlMode.kVelocity``) and an
  ``LcmPublisherSystem`` of ``hardware.command_channel`` that publishes only when
  forced, on an in-process bus (the run loop, ``diagrams.bus_run``, stamps each
  command with the wall clock and passes it on after its watchdog let it).
* ``BuildRobotSimDiagram`` -- ``redres robot-sim``: the Panda's plant (kinematic: q the
  integral of the commanded velocity) behind ``PandaCommandReceiver`` and
  ``PandaStatusSender``; ``CommandExpiry`` holds the arm (zero velocity) when the last
  command's ``utime`` is more than ``hardware.expire_s`` from the wall clock.
* ``check_status`` -- what is wrong with a status message (NaN, the joint count, the
  description's position limits, the robot mode), or None.

Time [s], positions [rad], velocities [rad/s].
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from drake import lcmt_panda_command, lcmt_panda_status
from pydrake.common.value import Value
from pydrake.lcm import DrakeLcm
from pydrake.manipulation import (
    PandaCommandReceiver,
    PandaCommandSender,
    PandaControlMode,
    PandaStatusReceiver,
    PandaStatusSender,
)
from pydrake.systems.framework import (
    BasicVector,
    Context,
    DiagramBuilder,
    LeafSystem,
    TriggerType,
)
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem
from pydrake.systems.primitives import ConstantVectorSource, Integrator

from redres.diagrams.builders import AddDrawnArm, ArmPorts
from redres.diagrams.config import ArmConfig, HardwareConfig

__all__ = [
    "CommandExpiry",
    "PandaBus",
    "AddPandaOnBus",
    "BuildRobotSimDiagram",
    "RobotSimDiagram",
    "check_status",
]

#: The robot modes of ``lcmt_panda_status`` under which we command: move and idle.
_COMMANDABLE_MODES = {lcmt_panda_status.kMove: "move", lcmt_panda_status.kIdle: "idle"}
_MODE_NAMES = {
    getattr(lcmt_panda_status, name): name[1:]
    for name in (
        "kOther",
        "kIdle",
        "kMove",
        "kGuiding",
        "kReflex",
        "kUserStopped",
        "kAutomaticErrorRecovery",
    )
}


def check_status(
    status: lcmt_panda_status, lower: np.ndarray, upper: np.ndarray, tolerance: float = 1e-6
) -> str | None:
    """What is wrong with ``status`` for an arm of ``len(lower)`` joints whose positions
    must lie in ``[lower, upper]`` [rad] (within ``tolerance``), or None: the joint
    count, a NaN or infinite position or velocity, a position outside the limits, a
    robot mode other than move or idle."""
    n = len(lower)
    if status.num_joints != n or len(status.joint_position) != n:
        return f"{status.num_joints} joints in the status, the arm has {n}"
    q = np.asarray(status.joint_position, dtype=float)
    v = np.asarray(status.joint_velocity, dtype=float)
    if not np.all(np.isfinite(q)):
        i = int(np.flatnonzero(~np.isfinite(q))[0])
        return f"joint_position[{i}] = {q[i]} (not a finite number)"
    if v.size != n or not np.all(np.isfinite(v)):
        return f"joint_velocity = {list(v)} (not {n} finite numbers)"
    outside = np.flatnonzero((q < lower - tolerance) | (q > upper + tolerance))
    if outside.size:
        i = int(outside[0])
        return (
            f"joint_position[{i}] = {q[i]:.6g} rad outside the description's limits "
            f"[{lower[i]:.6g}, {upper[i]:.6g}]"
        )
    if status.robot_mode not in _COMMANDABLE_MODES:
        name = _MODE_NAMES.get(status.robot_mode, str(status.robot_mode))
        return f"robot_mode = {name} (only move or idle are commanded)"
    return None


# ------------------------------------------------------------------- drive
@dataclass
class PandaBus:
    """The bus systems of ``AddPandaOnBus``.

    Attributes:
      lcm: the ``DrakeLcm`` of ``hardware.lcm_url``.
      status_receiver: Drake's ``PandaStatusReceiver`` (q, qdot measured).
      command_sender: Drake's ``PandaCommandSender`` (velocity mode).
      command_publisher: the ``LcmPublisherSystem`` of the command channel (forced
        publishes only).
    """

    lcm: DrakeLcm
    status_receiver: PandaStatusReceiver
    command_sender: PandaCommandSender
    command_publisher: LcmPublisherSystem


def _AddForcedPublisher(
    builder: DiagramBuilder, name: str, channel: str, message_type, lcm: DrakeLcm
) -> LcmPublisherSystem:
    """An ``LcmPublisherSystem`` of ``message_type`` on ``channel`` that publishes only
    when forced (``ForcedPublish``): the run loop, not the simulator, says when."""
    return builder.AddNamedSystem(
        name,
        LcmPublisherSystem.Make(
            channel,
            message_type,
            lcm,
            publish_triggers={TriggerType.kForced},
            use_cpp_serializer=True,
        ),
    )


def AddPandaOnBus(
    builder: DiagramBuilder,
    lcm: DrakeLcm,
    command_lcm: DrakeLcm,
    hardware: HardwareConfig,
    arm: ArmConfig,
    num_joints: int,
    time_step: float,
    collision: bool = False,
) -> tuple[ArmPorts, PandaBus]:
    """The robot on the bus as the tracing diagram's arm (``ArmPorts``: the measured
    q [rad] and qdot [rad/s] of the status on ``lcm``, the command input [rad/s]) and
    its bus systems; the plant (named ``plant``) only draws the measured positions.

    The commands are published on ``command_lcm`` (an in-process bus): Drake's
    ``PandaCommandSender`` stamps ``utime`` with the context's time, and the driver
    expires a command whose ``utime`` is not its wall clock, so the run loop stamps
    each one with this host's wall clock [us] and passes it on to ``lcm``."""
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    subscriber = builder.AddNamedSystem(
        "status_subscriber",
        LcmSubscriberSystem.Make(
            hardware.status_channel, lcmt_panda_status, lcm, use_cpp_serializer=True
        ),
    )
    receiver = builder.AddNamedSystem("status_receiver", PandaStatusReceiver(num_joints))
    builder.Connect(subscriber.get_output_port(), receiver.get_input_port())
    sender = builder.AddNamedSystem(
        "command_sender", PandaCommandSender(num_joints, PandaControlMode.kVelocity)
    )
    publisher = _AddForcedPublisher(
        builder, "command_publisher", hardware.command_channel, lcmt_panda_command, command_lcm
    )
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    plant, scene_graph, drawn = AddDrawnArm(builder, arm, time_step, collision)
    position = receiver.GetOutputPort("position_measured")
    builder.Connect(position, drawn)
    ports = ArmPorts(
        plant,
        scene_graph,
        position,
        receiver.GetOutputPort("velocity_measured"),
        sender.get_input_port(),
    )
    return ports, PandaBus(lcm, receiver, sender, publisher)


# --------------------------------------------------------------- robot-sim
class CommandExpiry(LeafSystem):
    """The commanded velocity [rad/s] while the last command is fresh, zero once its
    ``utime`` is more than ``expire_s`` [s] from this host's wall clock (or before any
    command): drake-franka-driver's rule with ``--expire_sec`` (it compares the
    command's ``utime`` with ``system_clock``, microseconds since the epoch).

    .. pydrake_system::

        name: CommandExpiry
        input_ports:
        - lcmt_panda_command
        - velocity
        output_ports:
        - velocity

    ``lcmt_panda_command`` is the Python message of an ``LcmSubscriberSystem``; the last
    command's ``utime`` is kept in the discrete state (updated every ``period`` [s]).
    The output reads the wall clock (``clock``, microseconds since the epoch: by default
    ``time.time``'s): it is the stand-in for a driver, not a pure function of the
    context."""

    def __init__(self, num_joints: int, expire_s: float, period: float, clock=None) -> None:
        super().__init__()
        self._n = num_joints
        self._expire_us = 1e6 * float(expire_s)
        self._clock = clock or (lambda: time.time() * 1e6)
        self._command = self.DeclareAbstractInputPort(
            "lcmt_panda_command", Value[object](lcmt_panda_command())
        )
        self._velocity = self.DeclareVectorInputPort("velocity", num_joints)
        # [utime of the last command [us]; -inf: none yet]
        self._state = self.DeclareDiscreteState(np.array([-math.inf]))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "velocity", num_joints, self._calc, prerequisites_of_calc={self.all_sources_ticket()}
        )

    def _update(self, context: Context, state) -> None:
        message = self._command.Eval(context)
        if message.num_joint_velocity == self._n:
            state.get_mutable_vector(self._state).set_value(np.array([float(message.utime)]))

    def fresh(self, context: Context) -> bool:
        """True while the last command's ``utime`` is within ``expire_s`` of now."""
        utime = context.get_discrete_state(self._state).get_value()[0]
        return abs(self._clock() - utime) <= self._expire_us

    def _calc(self, context: Context, output: BasicVector) -> None:
        if self.fresh(context):
            output.SetFromVector(self._velocity.Eval(context))
        else:
            output.SetFromVector(np.zeros(self._n))


@dataclass
class RobotSimDiagram:
    """``BuildRobotSimDiagram``'s diagram and the systems its loop reads."""

    diagram: object
    status_sender: PandaStatusSender
    status_publisher: LcmPublisherSystem
    expiry: CommandExpiry
    arm: Integrator


def BuildRobotSimDiagram(
    lcm: DrakeLcm, status_lcm: DrakeLcm, hardware: HardwareConfig, q0: np.ndarray
) -> RobotSimDiagram:
    """The stand-in for the driver: commands of ``hardware.command_channel`` on ``lcm``
    into ``PandaCommandReceiver`` (velocity mode), through ``CommandExpiry``, integrated
    into q from ``q0`` [rad] (kinematic); ``PandaStatusSender``'s status of q and the
    velocity published (when forced) on ``status_lcm`` (an in-process bus: the loop,
    ``experiments.robot_sim``, stamps it and passes it on, dropped or late as asked)."""
    n = len(q0)
    period = 1.0 / hardware.status_rate_hz
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    cpp_command = builder.AddNamedSystem(
        "command_subscriber",
        LcmSubscriberSystem.Make(
            hardware.command_channel, lcmt_panda_command, lcm, use_cpp_serializer=True
        ),
    )
    py_command = builder.AddNamedSystem(
        "command_watch",
        LcmSubscriberSystem.Make(hardware.command_channel, lcmt_panda_command, lcm),
    )
    receiver = builder.AddNamedSystem(
        "command_receiver", PandaCommandReceiver(n, PandaControlMode.kVelocity)
    )
    builder.Connect(cpp_command.get_output_port(), receiver.GetInputPort("lcmt_panda_command"))
    expiry = builder.AddNamedSystem("command_expiry", CommandExpiry(n, hardware.expire_s, period))
    builder.Connect(py_command.get_output_port(), expiry.GetInputPort("lcmt_panda_command"))
    builder.Connect(receiver.GetOutputPort("velocity"), expiry.GetInputPort("velocity"))
    arm = builder.AddNamedSystem("kinematic_arm", Integrator(n))
    arm.set_default_integral_value(q0)
    builder.Connect(expiry.GetOutputPort("velocity"), arm.get_input_port())
    builder.Connect(arm.get_output_port(), receiver.GetInputPort("position_measured"))
    sender = builder.AddNamedSystem("status_sender", PandaStatusSender(n))
    builder.Connect(arm.get_output_port(), sender.GetInputPort("position_measured"))
    builder.Connect(arm.get_output_port(), sender.GetInputPort("position_commanded"))
    builder.Connect(expiry.GetOutputPort("velocity"), sender.GetInputPort("velocity_measured"))
    builder.Connect(expiry.GetOutputPort("velocity"), sender.GetInputPort("velocity_commanded"))
    zeros = builder.AddNamedSystem("zero_torque", ConstantVectorSource(np.zeros(n)))
    for name in ("acceleration_commanded", "torque_commanded", "torque_measured"):
        builder.Connect(zeros.get_output_port(), sender.GetInputPort(name))
    builder.Connect(zeros.get_output_port(), sender.GetInputPort("torque_external"))
    publisher = _AddForcedPublisher(
        builder, "status_publisher", hardware.status_channel, lcmt_panda_status, status_lcm
    )
    builder.Connect(sender.get_output_port(), publisher.get_input_port())
    diagram = builder.Build()
    diagram.set_name("robot_sim")
    return RobotSimDiagram(diagram, sender, publisher, expiry, arm)
