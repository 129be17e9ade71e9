"""The plan of a ``redres reproduce``: its configurations, its conditions, and every job
with the slot its result fills in reproduce.json."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from pathlib import Path

from redres.diagrams.config import Config
from redres.experiments.compare import label, method_config, start_job, with_start
from redres.experiments.engine import ClimbJob, TraceJob
from redres.experiments.reproduce.fig7 import (
    TRANSIENT_S,
    condition_config_params,
    condition_starts,
    fig7_conditions,
    with_duration,
)
from redres.experiments.reproduce.settings import (
    CLIMBS,
    CONDITION_METHODS,
    METHODS,
    PAPER_START,
    PRECISE_SOLVER,
    STUDY_BASE,
    ReproduceSettings,
    climb_key,
    condition_name,
)
from redres.experiments.sweep import apply_overrides

__all__ = ["Configs", "Plan", "Slot", "plan_jobs", "reproduce_configs"]


@dataclass(frozen=True)
class Slot:
    """Where a job's result goes once it has run."""

    #: ``compare`` (a method from the default start), ``default_climb`` (a climb from it),
    #: ``run`` (a method from a random start) or ``climb`` (a climb from a random start).
    kind: str
    #: The condition ("base", a condition's name, or ``STUDY_BASE``).
    condition: str
    #: The random start's index; None for the default start.
    start: int | None
    #: The method ("0", "diffik", ...) or the climb ("eta0_analytic", ...).
    key: str


@dataclass
class Plan:
    """The jobs, and the slot of each."""

    jobs: list = field(default_factory=list)
    slots: list[Slot] = field(default_factory=list)

    def add(self, job, slot: Slot) -> None:
        self.jobs.append(job)
        self.slots.append(slot)


@dataclass
class Configs:
    """The configurations of a reproduction."""

    #: The runs from the default start (compare/) and its climbs.
    compare: Config
    #: The runs from the random starts (starts/), at ``starts_duration``.
    runs: Config
    #: The conditions study's runs, at ``condition_duration`` (``runs`` when not shorter).
    study: Config
    #: Condition name -> its overrides (the base first).
    conditions: dict[str, dict]
    #: Condition name -> its configuration (the base's: ``runs``).
    by_condition: dict[str, Config]
    #: Whether the conditions study has base runs of its own (its runs are shorter).
    study_base: bool

    @property
    def runs_of(self) -> list[str]:
        """The names under which reproduce.json keeps runs."""
        return [*self.conditions, *([STUDY_BASE] if self.study_base else [])]


def reproduce_configs(config: Config, settings: ReproduceSettings) -> Configs:
    """The configurations of ``settings`` from ``config``, every condition's checked."""
    compare = with_duration(config, settings.compare_duration)
    runs = copy.deepcopy(compare)
    if settings.starts_duration is not None:
        runs.simulation.duration = min(settings.starts_duration, compare.simulation.duration)
    conditions = _conditions(runs, settings)
    study = with_duration(runs, settings.condition_duration)
    by_condition = {
        name: apply_overrides(
            runs if name == "base" else study, condition_config_params(params), f"condition {name}"
        )
        for name, params in conditions.items()
    }
    study_base = settings.conditions and study is not runs
    return Configs(compare, runs, study, conditions, by_condition, study_base)


def _conditions(config: Config, settings: ReproduceSettings) -> dict[str, dict]:
    """condition name -> its overrides (the base first; the base alone when the study
    does not run)."""
    out = {"base": {}}
    if not settings.conditions:
        return out
    for key, values in settings.grid.items():
        for v in values:
            out[condition_name({key: v})] = {key: v}
    if settings.paper_start:
        out[condition_name(PAPER_START)] = dict(PAPER_START)
    if settings.measure_points:
        out |= _measure_point_conditions(config, settings)
    if settings.precise_solver:
        out["solver=precise"] = dict(PRECISE_SOLVER)
    # The transient's runs: TRANSIENT_S, or the conditions' duration where it is shorter.
    shortest = min(TRANSIENT_S, config.simulation.duration, settings.condition_duration or math.inf)
    fig7 = fig7_conditions(settings.fig7_grid, settings.fig7_factorial, shortest)
    for name, params in fig7.items():
        out.setdefault(name, params)
    return out


def _measure_point_conditions(config: Config, settings: ReproduceSettings) -> dict[str, dict]:
    """The conditions of where J is taken: each of ``settings.measure_points`` the arm has
    (and, with ``measure_point_force``, in the force formulation too)."""
    from redres.diagrams.arm import arm_kinematics

    plant = arm_kinematics(config).plant
    out = {}
    for frame in settings.measure_points:
        if not plant.HasFrameNamed(frame):
            continue
        out[f"measure_point={frame}"] = {"controller.measure_point": frame}
        if settings.measure_point_force:
            out[f"measure_point={frame}, formulation=force"] = {
                "controller.measure_point": frame,
                "controller.formulation": "force",
            }
    return out


def _condition_climbs(params: dict) -> bool:
    """The conditions that change the static climbs: the start posture, the measure point."""
    return "arm.start_eta0" in params or "controller.measure_point" in params


def _folder(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "._-" else "_" for ch in name)


def _add_climbs(
    plan: Plan,
    config: Config,
    out: Path,
    prefix: str,
    what: str,
    slot: Slot,
    iterations: int,
    pictures: bool = True,
) -> None:
    """Every climb of ``CLIMBS`` from ``config``'s start, each into ``out/<prefix><key>``,
    its slot ``slot`` with the climb's key; ``what`` names the start in the jobs' labels;
    ``pictures``: each climb's posture.png drawn (``ClimbJob.pictures``)."""
    for measure, gradient, *method in CLIMBS:
        key = climb_key(measure, gradient, *method)
        job = ClimbJob(
            f"{what} climb {key}",
            config,
            out / f"{prefix}{key}",
            measure,
            gradient,
            max_iterations=iterations,
            numeric_method=(method or ["climb"])[0],
            pictures=pictures,
        )
        plan.add(job, Slot(slot.kind, slot.condition, slot.start, key))


def _add_runs(plan: Plan, config: Config, out: Path, starts: list, methods, condition: str):
    """Each method from each start of ``starts`` (``compare.start_job``, into
    ``out/start_SS/method_K``)."""
    for i, q0 in enumerate(starts):
        for k in methods:
            plan.add(start_job(config, out, i, q0, k), Slot("run", condition, i, str(k)))


def _add_start_climbs(
    plan: Plan, config: Config, out: Path, starts: list, condition: str, iterations: int
) -> None:
    """The climbs from each start of ``starts``, into ``out/start_SS/<climb>``: their
    optimize.json alone (the report reads their figures; the pictures of the climbs from
    the default start are the report's, those of hundreds of random starts no one's)."""
    for i, q0 in enumerate(starts):
        folder = out / f"start_{i:02d}"
        slot = Slot("climb", condition, i, "")
        what = f"{condition} start {i}"
        _add_climbs(plan, with_start(config, q0), folder, "", what, slot, iterations, False)


def plan_jobs(
    configs: Configs, settings: ReproduceSettings, starts: list, out: Path, record: bool
) -> Plan:
    """Every job of a reproduction: the methods from the default start (compare/), the
    default start's climbs, the random starts' runs and climbs, the conditions study's
    runs (and its own base, when its runs are shorter) and climbs."""
    plan = Plan()
    for k in METHODS:
        folder = out / "compare" / f"method_{k}"
        job = TraceJob(f"compare {label(k)}", method_config(configs.compare, k), folder, record)
        plan.add(job, Slot("compare", "base", None, str(k)))
    iterations = settings.climb_iterations
    default = Slot("default_climb", "base", None, "")
    _add_climbs(plan, configs.compare, out, "optimize_", "default start", default, iterations)
    _add_runs(plan, configs.runs, out / "starts", starts, settings.starts_methods, "base")
    climbing = starts[: settings.climb_starts]
    _add_start_climbs(plan, configs.runs, out / "climbs", climbing, "base", iterations)
    first = starts[: settings.condition_starts]
    if configs.study_base:  # the study's own base
        folder = out / "conditions" / "base"
        _add_runs(plan, configs.study, folder, first, CONDITION_METHODS, STUDY_BASE)
    for name, c in configs.by_condition.items():
        if name == "base":
            continue
        folder = out / "conditions" / _folder(name)
        moved = condition_starts(c, configs.conditions[name], first)
        _add_runs(plan, c, folder, moved, CONDITION_METHODS, name)
        if _condition_climbs(configs.conditions[name]):  # the climbs change too
            _add_start_climbs(plan, c, folder / "climbs", first, name, iterations)
    return plan
