"""The one table of what the experiments read off a run's summary (``RunSummary``), by
name, in the units the name says; ``compare``'s starts.json and ``sweep``'s sweep.csv
each keep a selection of it."""

from __future__ import annotations

from collections.abc import Callable

from redres.diagrams.summary import RunSummary

__all__ = ["RUN_METRICS", "SWEEP_METRICS", "STARTS_METRICS", "select"]


def _mm(x: float | None) -> float | None:
    return None if x is None else 1e3 * x


#: Every metric of a run.
RUN_METRICS: dict[str, Callable[[RunSummary], object]] = {
    "tracking_error_rms_mm": lambda s: _mm(s.tracking_error_m.rms),
    "tracking_error_max_mm": lambda s: _mm(s.tracking_error_m.max),
    # None when the run is shorter than the settle time
    "tracking_error_after_settle_rms_mm": lambda s: _mm(s.tracking_error_after_settle_m.rms),
    "tracking_error_after_settle_max_mm": lambda s: _mm(s.tracking_error_after_settle_m.max),
    "eta0_initial": lambda s: s.eta0.initial,
    "eta0_min": lambda s: s.eta0.min,
    "eta2_min": lambda s: s.eta2.min,
    # the bounds of the run's controller section (b0, b2) and the time spent below them [s]
    "eta0_bound": lambda s: s.eta0.bound,
    "eta2_bound": lambda s: s.eta2.bound,
    "eta0_time_below_bound_s": lambda s: s.eta0.time_below_bound_s,
    "eta2_time_below_bound_s": lambda s: s.eta2.time_below_bound_s,
    "eta0_final": lambda s: s.eta0.final,
    "eta2_final": lambda s: s.eta2.final,
    "nu1_norm_max": lambda s: s.slack.nu1_norm_max,
    "alpha_x_mean": lambda s: s.alpha_x.mean,
    "beta_z_mean": lambda s: s.beta_z.mean,
    "gamma_x_mean": lambda s: s.gamma_x.mean,
    "gamma_z_mean": lambda s: s.gamma_z.mean,
    "cos_phi_mean": lambda s: s.cos_phi.mean,
    "w_beta_over_w_alpha_mean": lambda s: s.w_beta_over_w_alpha.mean,
    "fallback_ticks": lambda s: s.solver.fallback_ticks,
    # ticks whose solver did not report success (status ``solver_success`` 0)
    "unsolved_ticks": lambda s: s.solver.failures,
    "wall_time_s": lambda s: s.wall_time_s,
    # the run's wall time over its control ticks [us] (the whole diagram's, not the
    # controller's alone; on a shared machine, not a speed figure: see redres bench)
    "wall_time_per_tick_us": lambda s: 1e6 * s.wall_time_s / s.ticks if s.ticks else None,
    "complete": lambda s: s.complete,
}


def select(*names: str) -> dict[str, Callable[[RunSummary], object]]:
    """The metrics ``names`` of :data:`RUN_METRICS`, in that order."""
    return {name: RUN_METRICS[name] for name in names}


#: What starts.json keeps of each run (``compare``).
STARTS_METRICS = select(
    "tracking_error_rms_mm",
    "tracking_error_max_mm",
    "tracking_error_after_settle_rms_mm",
    "eta0_initial",
    "eta0_min",
    "eta2_min",
    "eta0_final",
    "eta2_final",
    "nu1_norm_max",
    "alpha_x_mean",
    "beta_z_mean",
    "gamma_x_mean",
    "gamma_z_mean",
    "cos_phi_mean",
    "w_beta_over_w_alpha_mean",
    "fallback_ticks",
    "complete",
    # what the peers' table reads
    "eta0_bound",
    "eta2_bound",
    "eta0_time_below_bound_s",
    "eta2_time_below_bound_s",
    "unsolved_ticks",
    "wall_time_per_tick_us",
)

#: The metrics of sweep.csv, sweep.md and the figures (``sweep``).
SWEEP_METRICS = select(
    "tracking_error_rms_mm",
    "tracking_error_after_settle_max_mm",
    "eta0_min",
    "eta2_min",
    "alpha_x_mean",
    "beta_z_mean",
    "w_beta_over_w_alpha_mean",
    "fallback_ticks",
    "wall_time_s",
)
