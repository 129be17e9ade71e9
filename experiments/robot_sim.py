"""``redres robot-sim``: the stand-in for drake-franka-driver on the LCM bus.

The Panda's plant (``diagrams.hardware.BuildRobotSimDiagram``, kinematic) at the
configuration's start posture, paced in real time, publishing ``lcmt_panda_status`` on
``hardware.status_channel`` at ``hardware.status_rate_hz`` (``utime``: this host's wall
clock [us] when the status was taken, ``robot_utime`` the plant's time [us],
``robot_mode`` move) and holding the arm when the
last command is older than ``hardware.expire_s``. ``drop`` (a fraction) of the statuses
are not sent; each sent one goes out ``delay_s`` late. Runs until Ctrl-C (or
``duration`` [s]).
"""

from __future__ import annotations

import collections
import sys
import time

import numpy as np
from drake import lcmt_panda_status
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from redres.diagrams.hardware import BuildRobotSimDiagram
from redres.diagrams.interrupt import StopOnInterrupt
from redres.diagrams.scenario import Scenario

__all__ = ["RobotSim", "run_robot_sim"]


class RobotSim:
    """The robot, a step at a time: :meth:`poll` does what is due (the statuses whose
    time came published, the plant advanced to the status period's tick when its wall
    time came and its status stamped and queued). ``run_robot_sim`` polls it in its own
    loop; a caller may poll it from another loop (one process, one ``memq://`` bus:
    ``experiments.bench.bus``). The wall clock starts at the first poll."""

    def __init__(
        self,
        scenario: Scenario,
        lcm: DrakeLcm,
        drop: float = 0.0,
        delay_s: float = 0.0,
        seed: int = 0,
    ) -> None:
        hardware = scenario.config.hardware
        self.lcm = lcm
        self.period = 1.0 / hardware.status_rate_hz  # [s]
        self.counts = {"published": 0, "dropped": 0, "commands_fresh_ticks": 0}
        self._inner = DrakeLcm("memq://")
        self._built = BuildRobotSimDiagram(lcm, self._inner, hardware, scenario.q0)
        self._outgoing: collections.deque = collections.deque()  # (due wall time, bytes)
        self._rng = np.random.default_rng(seed)
        self._drop, self._delay_s = drop, delay_s
        self._channel = hardware.status_channel
        self._inner.Subscribe(self._channel, self._stamp)
        self._simulator = Simulator(self._built.diagram)
        context = self._simulator.get_context()
        self._publisher_context = self._built.status_publisher.GetMyContextFromRoot(context)
        self._expiry_context = self._built.expiry.GetMyContextFromRoot(context)
        self._arm_context = self._built.arm.GetMyContextFromRoot(context)
        self._simulator.Initialize()
        self._start: float | None = None
        self.k = 0  # the status period's ticks done

    def _stamp(self, data: bytes) -> None:
        status = lcmt_panda_status.decode(data)
        # The robot's own clock (PandaStatusSender's utime: the plant's time [us]), as
        # the driver's robot_utime is libfranka's; utime this host's wall clock [us].
        status.robot_utime = status.utime
        status.utime = int(time.time() * 1e6)
        status.robot_mode = lcmt_panda_status.kMove
        if self._drop > 0 and self._rng.random() < self._drop:
            self.counts["dropped"] += 1
            return
        self._outgoing.append((time.perf_counter() + self._delay_s, status.encode()))

    @property
    def next_time(self) -> float:
        """[s] The plant's time at the next tick."""
        return (self.k + 1) * self.period

    def _publish_due(self, now: float) -> None:
        while self._outgoing and self._outgoing[0][0] <= now:
            self.lcm.Publish(self._channel, self._outgoing.popleft()[1])
            self.counts["published"] += 1

    def poll(self) -> float:
        """Does what is due; returns [s] until the next thing is (0: a tick is late)."""
        now = time.perf_counter()
        if self._start is None:
            self._start = now
        self._publish_due(now)
        if now >= self._start + self.next_time:
            self.k += 1
            self._simulator.AdvanceTo(self.k * self.period)
            if self._built.expiry.fresh(self._expiry_context):
                self.counts["commands_fresh_ticks"] += 1
            self._built.status_publisher.ForcedPublish(self._publisher_context)
            self._inner.HandleSubscriptions(0)  # stamped, queued
            now = time.perf_counter()
            self._publish_due(now)
        due = self._start + self.next_time
        if self._outgoing:
            due = min(due, self._outgoing[0][0])
        return max(0.0, due - now)

    def final_position(self) -> list[float]:
        """[rad] The arm's q now."""
        return self._built.arm.get_output_port().Eval(self._arm_context).tolist()


def run_robot_sim(
    scenario: Scenario,
    drop: float = 0.0,
    delay_s: float = 0.0,
    duration: float | None = None,
    seed: int = 0,
    lcm: DrakeLcm | None = None,
) -> dict:
    """Runs the robot until Ctrl-C (or ``duration`` [s] of wall time); returns counts
    (``published``, ``dropped``, ``commands_fresh_ticks``, ``final_position``)."""
    lcm = lcm or DrakeLcm(scenario.config.hardware.lcm_url)
    robot = RobotSim(scenario, lcm, drop, delay_s, seed)
    with StopOnInterrupt() as stop:
        while not stop.requested:
            if duration is not None and robot.next_time > duration:
                break
            wait = robot.poll()
            if wait > 0:  # paced: the commands handled while waiting
                lcm.HandleSubscriptions(max(0, min(int(wait * 1e3), 1)))
                if wait < 1e-3:
                    time.sleep(wait)
    counts = dict(robot.counts)
    counts["final_position"] = robot.final_position()
    return counts


def print_counts(counts: dict) -> None:
    print(
        f"redres robot-sim: {counts['published']} statuses published, {counts['dropped']} dropped",
        file=sys.stderr,
        flush=True,
    )
