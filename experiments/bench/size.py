"""How much ``redres bench`` measures: one size for every section, ``FULL`` by default
and ``QUICK`` with ``--quick``."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["BenchSize", "FULL", "QUICK"]


@dataclass(frozen=True)
class BenchSize:
    """The sizes of every section of ``redres bench``. ``quick``: the sections' short
    forms as well (no full-length run and no comparison in ``simulation``, the peers
    on the PR2 alone, no closed loop per setting in ``precision``)."""

    quick: bool
    states: int  # per batch: the per-call timings, the peers, the pose task
    rounds: int  # batches of each, interleaved
    warm_start_ticks: int  # the warm-start experiment's closed-loop ticks
    osqp_states: int  # the OSQP settings' consecutive closed-loop ticks
    osqp_rounds: int
    simulation_s: float  # [s] simulated by the kinematic and the dynamic trace each
    collision_states: int
    collision_rounds: int
    startup_rounds: int  # fresh processes timed
    bus_s: float  # [s] of driving per transport and rate
    precision_s: float  # [s] each precision scenario's closed loop
    precision_ticks: int  # ticks timed per scenario
    precision_passes: int  # times each of them is timed


FULL = BenchSize(
    quick=False,
    states=100,
    rounds=15,
    warm_start_ticks=400,
    osqp_states=60,
    osqp_rounds=6,
    simulation_s=60.0,
    collision_states=40,
    collision_rounds=8,
    startup_rounds=5,
    bus_s=8.0,
    precision_s=20.0,
    precision_ticks=100,
    precision_passes=10,
)
QUICK = BenchSize(
    quick=True,
    states=40,
    rounds=8,
    warm_start_ticks=200,
    osqp_states=20,
    osqp_rounds=3,
    simulation_s=10.0,
    collision_states=20,
    collision_rounds=4,
    startup_rounds=3,
    bus_s=2.0,
    precision_s=5.0,
    precision_ticks=20,
    precision_passes=5,
)
