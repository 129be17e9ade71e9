"""The summary of a run (``summary.json``), computed incrementally from the log chunks
as the simulation goes, so that its memory does not grow with simulated time.

Log sample k is taken at t_k = k h (h the control period). The measures at t_k are
those of q(t_k) and the reference at t_k; the controller's status at t_k is that of the
tick at t_(k-1) (Drake publishes before the update due at the same time), so sample 0
holds no tick and a run of duration T has T / h ticks.

Statistics skip samples whose measures are not finite (an input that was not finite;
the controller fell back there) and count them (``non_finite_samples``).

``command_limits`` holds, for the velocity, the acceleration and the jerk of the commands
as sent (the logged ``commanded_velocity``, one sample a tick: sample k is the command of
the tick at t_(k-1), sample 0 the zero held before the first tick, the arm at rest
before it), the largest ``|value| / limit`` over the run and the joints: the velocity
against the controller's limit (``velocity_limit_scale`` times the model's), the
acceleration ``(u_k - u_(k-1)) / h`` against ``controller.joint_acceleration_limit``,
the jerk ``(u_k - 2 u_(k-1) + u_(k-2)) / h^2`` against ``controller.joint_jerk_limit``;
null where there is no limit (or no command was given to the summary).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from redres.diagrams.config import Config, config_to_dict
from redres.diagrams.reference import RunReference
from redres.models.descriptions import ArmModel
from redres.systems.measure_evaluator import MEASURE_INDEX
from redres.systems.qp_controller import STATUS_INDEX

__all__ = [
    "ActiveFractions",
    "BoundStats",
    "RunSummary",
    "SampleStats",
    "SlackStats",
    "SolverStats",
    "SummaryAccumulator",
]

_M = MEASURE_INDEX
_S = STATUS_INDEX


# --------------------------------------------------------------- typed summary
@dataclass
class SampleStats:
    """Statistics of one signal over the samples of a run (None: no sample)."""

    min: float | None = None
    max: float | None = None
    mean: float | None = None
    rms: float | None = None
    initial: float | None = None
    final: float | None = None


@dataclass
class BoundStats(SampleStats):
    """A measure kept above a bound: its statistics and the time spent below it [s]."""

    bound: float = 0.0
    time_below_bound_s: float = 0.0
    min_after_settle: float | None = None  # the minimum from the settle time on


@dataclass
class SolverStats:
    failures: int = 0
    fallback_ticks: int = 0
    mean_iterations: float | None = None
    max_iterations: float | None = None


@dataclass
class SlackStats:
    nu0_max: float | None = None  # [1/s]
    nu1_norm_max: float | None = None  # [m/s]
    nu2_max: float | None = None  # [1/s]


@dataclass
class ActiveFractions:
    """Fraction of the ticks in which a row (or any joint bound) was at its bound."""

    singularity_row: float | None = None
    orientation_row: float | None = None
    any_joint_limit: float | None = None


@dataclass
class RunSummary:
    """What a run did, in numbers (``summary.json``)."""

    method: int | str
    mode: str
    formulation: str
    feedforward: bool
    complete: bool
    duration_s: float
    requested_duration_s: float
    ticks: int
    settle_time_s: float
    tracking_error_m: SampleStats
    tracking_error_after_settle_m: SampleStats
    eta0: BoundStats
    eta2: BoundStats
    alpha_x: SampleStats
    beta_z: SampleStats
    gamma_x: SampleStats
    gamma_z: SampleStats
    cos_phi: SampleStats
    w_beta_over_w_alpha: SampleStats
    eta3: SampleStats
    solver: SolverStats
    slack: SlackStats
    active_fraction: ActiveFractions
    non_finite_samples: int
    wall_time_s: float
    real_time_factor: float | None
    warnings: list[str] = field(default_factory=list)
    #: the arm's description: file, base frame, joints held fixed [rad or m], meshes
    #: (converted, from_cache, kept, left_out) and Drake's parser messages.
    model: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    #: distances to obstacles, the plate and the arm itself (diagrams.obstacles.
    #: CollisionSummary); None when the run checked none.
    collision: dict | None = None
    #: kind (lissajous | path), length_m, duration_s (one traversal), corners (stops)
    reference: dict = field(default_factory=dict)
    #: {velocity, acceleration, jerk}: {max_ratio}, the largest ``|value| / limit`` of the
    #: commands as sent (the module docstring); max_ratio null where there is no limit.
    command_limits: dict = field(default_factory=dict)
    #: ``redres drive``'s robot on the bus: status_received, status_late (arrived more
    #: than a control tick after it was taken), status_missing (gaps in its robot_utime),
    #: watchdog_stops, commands_withheld (computed from a status that had grown older
    #: than expire_s: not sent), commands_sent, latency_us {p50, p99, max} (a status
    #: received to its command published [us]), tick_us {p50, p99, max} (the diagram's
    #: tick, the controller's update [us]), tick_within_period and latency_within_period
    #: (the fractions of ticks and of latencies at most one control period, 1 /
    #: rate_hz); None for a simulation.
    hardware: dict | None = None

    def to_json(self) -> dict:
        """A JSON-ready dict (no NaN, no inf)."""
        return _finite_json(dataclasses.asdict(self))

    @classmethod
    def from_json(cls, data: dict) -> RunSummary:
        """The inverse of :meth:`to_json` (e.g. a summary.json read back)."""
        kwargs = {}
        for f in dataclasses.fields(cls):
            value = data.get(f.name)
            tp = _SECTION_TYPES.get(f.name)
            kwargs[f.name] = tp(**value) if tp is not None and value is not None else value
        return cls(**kwargs)


_SECTION_TYPES = {
    "tracking_error_m": SampleStats,
    "tracking_error_after_settle_m": SampleStats,
    "eta0": BoundStats,
    "eta2": BoundStats,
    "alpha_x": SampleStats,
    "beta_z": SampleStats,
    "gamma_x": SampleStats,
    "gamma_z": SampleStats,
    "cos_phi": SampleStats,
    "w_beta_over_w_alpha": SampleStats,
    "eta3": SampleStats,
    "solver": SolverStats,
    "slack": SlackStats,
    "active_fraction": ActiveFractions,
}


# --------------------------------------------------------------- accumulation
class _Running:
    """min, max, sum, sum of squares, first and last of a stream of finite samples.

    The sums are taken over fixed blocks of ``BLOCK`` samples (the last block at the
    end), whatever the chunks the samples come in: the run loop sizes its chunks by wall
    time, and sums over other partitions would differ in the last bits."""

    BLOCK = 4096

    def __init__(self) -> None:
        self.count = 0
        self.total = 0.0
        self.squares = 0.0
        self.low = math.inf
        self.high = -math.inf
        self.first: float | None = None
        self.last: float | None = None
        self._pending: list[np.ndarray] = []
        self._pending_count = 0

    def add(self, x: np.ndarray) -> None:
        x = x[np.isfinite(x)]
        if x.size == 0:
            return
        if self.first is None:
            self.first = float(x[0])
        self.last = float(x[-1])
        self.count += x.size
        self.low = min(self.low, float(np.min(x)))
        self.high = max(self.high, float(np.max(x)))
        self._pending.append(x.copy())
        self._pending_count += x.size
        if self._pending_count >= self.BLOCK:
            self._sum_blocks()

    def _sum_blocks(self) -> None:
        pending = np.concatenate(self._pending)
        whole = pending.size - pending.size % self.BLOCK
        for start in range(0, whole, self.BLOCK):
            block = pending[start : start + self.BLOCK]
            self.total += float(np.sum(block))
            self.squares += float(block @ block)
        rest = pending[whole:]
        self._pending = [rest] if rest.size else []
        self._pending_count = rest.size

    def stats(self, cls=SampleStats, **extra) -> SampleStats:
        if self.count == 0:
            return cls(**extra)
        total, squares = self.total, self.squares
        if self._pending_count:  # the last, partial block (left pending: more may come)
            rest = np.concatenate(self._pending)
            total += float(np.sum(rest))
            squares += float(rest @ rest)
        return cls(
            min=self.low,
            max=self.high,
            mean=total / self.count,
            rms=math.sqrt(squares / self.count),
            initial=self.first,
            final=self.last,
            **extra,
        )


class _CommandRates:
    """The largest |velocity|, |acceleration| and |jerk| over their limits, of the
    commands (one a control tick) streamed in chunks; the arm at rest before the first."""

    def __init__(self, h: float, velocity, acceleration, jerk) -> None:
        self._h = h
        self._limits = {"velocity": velocity, "acceleration": acceleration, "jerk": jerk}
        self._max = {name: None for name in self._limits}
        self._before: np.ndarray | None = None  # the two commands before the chunk
        self._next_tick = 0

    def add(self, time: np.ndarray, command: np.ndarray) -> None:
        # One sample a tick, on the tick's time: a sample off the grid (a final publish
        # between ticks) repeats the command held, and is no new command.
        k = np.rint(time / self._h)
        on_tick = (np.abs(time - k * self._h) <= 1e-9 * np.maximum(1.0, time)) & (
            k >= self._next_tick
        )
        command = command[on_tick]
        if command.shape[0] == 0:
            return
        self._next_tick = int(k[on_tick][-1]) + 1
        n = command.shape[1]
        if self._before is None:
            self._before = np.zeros((2, n))
        u = np.concatenate((self._before, command))
        self._before = u[-2:].copy()
        h = self._h
        values = {
            "velocity": u[2:],
            "acceleration": (u[2:] - u[1:-1]) / h,
            "jerk": (u[2:] - 2.0 * u[1:-1] + u[:-2]) / (h * h),
        }
        for name, value in values.items():
            limit = self._limits[name]
            if limit is None:
                continue
            limit = np.broadcast_to(np.asarray(limit, float), (n,))
            finite = np.isfinite(limit)
            if not np.any(finite):
                continue
            ratio = np.abs(value[:, finite]) / limit[finite]
            ratio = ratio[np.isfinite(ratio)]
            if ratio.size:
                top = float(np.max(ratio))
                old = self._max[name]
                self._max[name] = top if old is None else max(old, top)

    def to_json(self) -> dict:
        return {name: {"max_ratio": value} for name, value in self._max.items()}


class SummaryAccumulator:
    """Builds a run's ``RunSummary`` from its log chunks (``add``), then ``finish``."""

    _MEASURES = ("eta1_norm", "eta0", "eta2", "alpha_x", "beta_z", "gamma_x", "gamma_z")
    _MEASURES += ("cos_phi", "w_beta_over_w_alpha", "eta3")
    _STATUS = ("nu0", "nu1_norm", "nu2", "solver_iterations")

    def __init__(
        self,
        config: Config,
        reference: RunReference,
        model: ArmModel | None = None,
        velocity_limits=None,
    ) -> None:
        """``reference``: the run's (``Scenario.reference``). ``model``: what the arm's
        description loaded; its warnings (e.g. a mesh left out) are the summary's first
        warnings. ``velocity_limits``: the model's
        joint velocity limits [rad/s] (``ArmKinematics.velocity_limits``), for
        ``command_limits.velocity`` (None: its max_ratio is null)."""
        self._config = config
        self._model = model
        ct = config.controller
        self._h = config.control_period
        self._rates = _CommandRates(
            self._h,
            None
            if velocity_limits is None
            else ct.velocity_limit_scale * np.asarray(velocity_limits, float),
            ct.joint_acceleration_limit,
            ct.joint_jerk_limit,
        )
        self._settle = config.simulation.settle_time
        # The fastest the reference moves [m/s]: along the curve (or path), plus the
        # plate's motion (its translation, and its rotation about its origin times the
        # curve's reach).
        motion = config.plate.motion
        speed, reach = reference.speed_and_reach()
        if motion.moving:
            speed += abs(motion.omega) * (math.hypot(*motion.xyz) + reach * math.hypot(*motion.rpy))
        lag = speed / ct.k1 if ct.k1 > 0 else math.inf
        #: after the settle time, the tool counts as "off the curve" beyond this [m]
        self.off_threshold = max(2.0 * (0.0 if ct.feedforward else lag), 1e-3)
        self._m = {name: _Running() for name in self._MEASURES}
        self._after = _Running()
        self._after_min = {"eta0": _Running(), "eta2": _Running()}
        self._s = {name: _Running() for name in self._STATUS}
        self._abs_slack = {"nu0": _Running(), "nu2": _Running()}
        self._samples = 0
        self._last_time = 0.0
        self._ticks = 0
        self._failures = 0
        self._fallbacks = 0
        self._active = {"singularity": 0, "orientation": 0, "limits": 0}
        self._below = {"eta0": 0, "eta2": 0}
        self._off = 0
        # Whether the last sample so far was counted below / off: a sample holds until
        # the next one, and the run's last sample (its end time) until no later time.
        self._last_counted = {"eta0": False, "eta2": False, "off": False}
        self._off_worst = 0.0
        self._non_finite = 0
        self._notes: list[str] = []
        # Taken now, not at ``finish``: it samples the whole curve, which would delay the
        # outputs of a run stopped by Ctrl-C.
        self._reference = reference.info()

    def warn(self, text: str) -> None:
        """A warning of the run's own (e.g. from loading the model) for the summary."""
        if text not in self._notes:
            self._notes.append(text)

    def add(self, time: np.ndarray, measures: np.ndarray, status: np.ndarray, command=None) -> None:
        """One chunk: sample times (N,) [s], the measures (N, len(MEASURE_NAMES)) and the
        controller's status (N, len(STATUS_NAMES)) logged at those times; ``command``
        the commanded velocity (N, n) [rad/s] logged then (for ``command_limits``)."""
        if time.size == 0:
            return
        if command is not None:
            self._rates.add(time, command)
        if self._samples == 0:
            status = status[1:]  # sample 0 holds no tick
        self._samples += time.size
        self._last_time = float(time[-1])
        finite = np.all(np.isfinite(measures), axis=1)
        self._non_finite += int(np.count_nonzero(~finite))
        for name, acc in self._m.items():
            acc.add(measures[:, _M[name]])
        e = measures[:, _M["eta1_norm"]]
        after = (time >= self._settle) & finite
        self._after.add(e[after])
        for name, acc in self._after_min.items():
            acc.add(measures[after, _M[name]])
        ct = self._config.controller
        below = {
            "eta0": finite & (measures[:, _M["eta0"]] < ct.b0),
            "eta2": finite & (measures[:, _M["eta2"]] < ct.b2),
        }
        for name, rows in below.items():
            self._below[name] += int(np.count_nonzero(rows))
            self._last_counted[name] = bool(rows[-1])
        off = after & (e > self.off_threshold)
        self._off += int(np.count_nonzero(off))
        self._last_counted["off"] = bool(off[-1])
        if np.any(after):
            self._off_worst = max(self._off_worst, float(np.max(e[after])))
        if status.shape[0]:
            self._ticks += status.shape[0]
            self._failures += int(np.count_nonzero(status[:, _S["solver_success"]] == 0))
            self._fallbacks += int(np.count_nonzero(status[:, _S["fallback"]]))
            for name, acc in self._s.items():
                acc.add(status[:, _S[name]])
            for name, acc in self._abs_slack.items():
                acc.add(np.abs(status[:, _S[name]]))
            self._active["singularity"] += int(np.sum(status[:, _S["singularity_row_active"]]))
            self._active["orientation"] += int(np.sum(status[:, _S["orientation_row_active"]]))
            self._active["limits"] += int(np.count_nonzero(status[:, _S["joint_limits_active"]]))

    def finish(self, complete: bool, wall_time_s: float) -> RunSummary:
        c = self._config
        ct = c.controller
        ticks = self._ticks
        m = self._m
        s = self._s
        duration = self._last_time
        return RunSummary(
            method=ct.method,
            mode=c.simulation.mode,
            formulation=ct.formulation,
            feedforward=ct.feedforward,
            complete=bool(complete),
            duration_s=duration,
            requested_duration_s=float(c.simulation.duration),
            ticks=ticks,
            settle_time_s=float(self._settle),
            tracking_error_m=m["eta1_norm"].stats(),
            tracking_error_after_settle_m=self._after.stats(),
            eta0=m["eta0"].stats(
                BoundStats,
                bound=ct.b0,
                time_below_bound_s=self._held("eta0", self._below["eta0"]),
                min_after_settle=self._after_min["eta0"].stats().min,
            ),
            eta2=m["eta2"].stats(
                BoundStats,
                bound=ct.b2,
                time_below_bound_s=self._held("eta2", self._below["eta2"]),
                min_after_settle=self._after_min["eta2"].stats().min,
            ),
            alpha_x=m["alpha_x"].stats(),
            beta_z=m["beta_z"].stats(),
            gamma_x=m["gamma_x"].stats(),
            gamma_z=m["gamma_z"].stats(),
            cos_phi=m["cos_phi"].stats(),
            w_beta_over_w_alpha=m["w_beta_over_w_alpha"].stats(),
            eta3=m["eta3"].stats(),
            solver=SolverStats(
                failures=self._failures,
                fallback_ticks=self._fallbacks,
                mean_iterations=s["solver_iterations"].stats().mean,
                max_iterations=s["solver_iterations"].stats().max,
            ),
            slack=SlackStats(
                nu0_max=self._abs_slack["nu0"].stats().max,
                nu1_norm_max=s["nu1_norm"].stats().max,
                nu2_max=self._abs_slack["nu2"].stats().max,
            ),
            active_fraction=ActiveFractions(
                singularity_row=self._active["singularity"] / ticks if ticks else None,
                orientation_row=self._active["orientation"] / ticks if ticks else None,
                any_joint_limit=self._active["limits"] / ticks if ticks else None,
            ),
            non_finite_samples=self._non_finite,
            wall_time_s=float(wall_time_s),
            real_time_factor=duration / wall_time_s if wall_time_s > 0 else None,
            warnings=(self._model.warnings if self._model else []) + self._warnings(),
            model=_model_json(self._model),
            config=config_to_dict(c),
            reference=self._reference,
            command_limits=self._rates.to_json(),
        )

    def _held(self, name: str, count: int) -> float:
        """[s] the time ``count`` samples hold, each until the next sample: the run's last
        sample (``name``'s, when counted) holds for none."""
        return (count - int(self._last_counted[name])) * self._h

    def _warnings(self) -> list[str]:
        """What the run violated, in words: time outside each bound, worst values,
        fallbacks, active limits."""
        out = list(self._notes)
        ct = self._config.controller
        for name, bound, what in (
            ("eta0", ct.b0, "the singular-region bound b0"),
            ("eta2", ct.b2, "the orientation bound b2"),
        ):
            if self._below[name]:
                out.append(
                    f"{name} was below {what} = {bound:.4g} for "
                    f"{self._held(name, self._below[name]):.3f} s "
                    f"(worst {self._m[name].low:.4g})"
                )
        if self._off:
            out.append(
                f"after the settle time the tool was more than {1e3 * self.off_threshold:.3g} "
                f"mm off the curve for {self._held('off', self._off):.3f} s (worst "
                f"{1e3 * self._off_worst:.4g}"
                " mm)"
            )
        if self._fallbacks:
            out.append(
                f"{self._fallbacks} ticks fell back to zero velocity (solver failure or bad input)"
                + (
                    ", braking toward it within the acceleration and jerk limits"
                    if ct.rate_limited
                    else ""
                )
            )
        if self._non_finite:
            out.append(
                f"{self._non_finite} logged samples had non-finite measures (a non-finite "
                "input); the statistics skip them"
            )
        if self._ticks and self._active["limits"]:
            share = 100 * self._active["limits"] / self._ticks
            what = "position or velocity"
            if ct.rate_limited:
                what = "position, velocity, acceleration or jerk"
            out.append(f"joint {what} limits were active in {share:.3g} % of the ticks")
        return out


def _model_json(model: ArmModel | None) -> dict:
    if model is None:
        return {}
    return {
        "file": str(model.path),
        "base_frame": model.base_frame,
        "locked_positions": dict(model.locked_positions),
        "meshes": dataclasses.asdict(model.meshes),
        "parser_messages": list(model.parser_messages),
    }


def _finite_json(obj):
    """Replaces NaN and inf (which JSON cannot hold) by None, recursively."""
    if isinstance(obj, dict):
        return {k: _finite_json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite_json(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, np.floating | np.integer):
        return _finite_json(obj.item())
    return obj
