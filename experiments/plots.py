"""PNG plots of one or several runs (matplotlib, no display needed).

Each function takes a list of ``(label, logs, config)``: ``logs`` a ``RunLogs``
(``diagrams.logs``). Units on every axis.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from redres.experiments.outputs import atomic_write  # noqa: E402
from redres.systems.measure_evaluator import MEASURE_INDEX  # noqa: E402
from redres.systems.plate_motion import plate_pose  # noqa: E402

__all__ = ["PLOTTED_SIGNALS", "plot_constraints", "plot_ratios", "plot_tool_path", "save_figure"]

#: The logged signals the plots read (``logs.npz`` names).
PLOTTED_SIGNALS = ("reference", "measures")

_M = MEASURE_INDEX
_COLORS = ["tab:blue", "tab:orange", "tab:green", "tab:red", "tab:purple", "tab:brown"]


def save_figure(fig, path: str | Path) -> Path:
    """Writes ``fig`` as a PNG (atomically) and closes it."""

    def write(tmp: Path) -> None:
        fig.savefig(tmp, format="png", dpi=110)

    try:
        return atomic_write(path, write)
    finally:
        plt.close(fig)


def _in_plate(points_W: np.ndarray, config, times: np.ndarray | None = None) -> np.ndarray:
    """Points (N, 3) in W expressed in the plate's frame P: at rest, or, for a moving
    plate and the points' ``times`` [s], in the plate's frame at each point's time."""
    if times is None or not config.plate.motion.moving:
        X_WP = config.X_WP
        R = X_WP.rotation().matrix()
        return (points_W - X_WP.translation()) @ R  # rows: R_WP^T (p - p_WP)
    out = np.empty_like(points_W)
    for k, (t, p) in enumerate(zip(times, points_W, strict=True)):
        X_WP, _ = plate_pose(float(t), config.X_WP, config.plate.motion)
        out[k] = X_WP.inverse().multiply(p)
    return out


def _draw_paths(ax, runs, moving_frame: bool) -> None:
    from redres.diagrams.reference import resolve_reference

    config0 = runs[0][2]
    curve = _in_plate(resolve_reference(config0).points_W().T, config0) * 1e3
    whole = "closed curve" if config0.path is None else "path"
    ax.plot(curve[:, 0], curve[:, 1], color="0.75", lw=4, label=f"reference ({whole})")
    t0 = runs[0][1].time if moving_frame else None
    ref = _in_plate(runs[0][1].p_WC, config0, t0) * 1e3
    ax.plot(ref[:, 0], ref[:, 1], color="k", lw=1.2, ls="--", label="reference (this run)")
    for i, (label, logs, config) in enumerate(runs):
        tool = _in_plate(logs.p_WT, config, logs.time if moving_frame else None) * 1e3
        ax.plot(tool[:, 0], tool[:, 1], color=_COLORS[i % len(_COLORS)], lw=1.0, label=label)
        ax.plot(tool[0, 0], tool[0, 1], "o", color=_COLORS[i % len(_COLORS)], ms=4)
    ax.set_xlabel("x_P [mm]")
    ax.set_ylabel("y_P [mm]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def plot_tool_path(runs, path: str | Path, title: str = "Tool path on the plate") -> Path:
    """The reference and each run's tool tip in the plate's x-y plane [mm]. For a moving
    plate, two panels: in the plate's rest frame (the path the plate's motion sweeps),
    and on the moving plate itself (where the tool should trace the curve)."""
    moving = runs[0][2].plate.motion.moving
    fig, axes = plt.subplots(1, 2 if moving else 1, figsize=(12.0 if moving else 6.4, 6.8))
    axes = np.atleast_1d(axes)
    if moving:
        _draw_paths(axes[0], runs, moving_frame=False)
        axes[0].set_title(f"{title}: in the plate's rest frame")
        _draw_paths(axes[1], runs, moving_frame=True)
        axes[1].set_title("on the moving plate")
    else:
        _draw_paths(axes[0], runs, moving_frame=False)
        axes[0].set_title(title)
    axes[0].legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)


def _panels(runs, path, title, panels, bounds=None) -> Path:
    """Three stacked plots against time [s]: ``panels`` are (measure, y label, scale)."""
    fig, axes = plt.subplots(len(panels), 1, figsize=(8.0, 7.5), sharex=True)
    for i, (label, logs, _config) in enumerate(runs):
        color = _COLORS[i % len(_COLORS)]
        for ax, (name, _, scale) in zip(axes, panels, strict=True):
            ax.plot(
                logs.time,
                scale * logs["measures"][:, _M[name]],
                color=color,
                lw=1.0,
                label=label,
            )
    for ax, (name, ylabel, _) in zip(axes, panels, strict=True):
        if bounds and name in bounds:
            value, text = bounds[name]
            ax.axhline(value, color="r", ls="--", lw=1.0, label=text)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("time [s]")
    axes[0].set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_constraints(runs, path: str | Path, title: str = "Constraints") -> Path:
    """|eta1| [mm], eta0 with b0 and eta2 with b2 against time [s]."""
    ct = runs[0][2].controller
    return _panels(
        runs,
        path,
        title,
        [
            ("eta1_norm", "|eta1| tracking error [mm]", 1e3),
            ("eta0", "eta0 = sqrt(det(J J^T))", 1.0),
            ("eta2", "eta2 = z_T . z_C [1]", 1.0),
        ],
        bounds={
            "eta0": (ct.b0, f"b0 = {ct.b0:.3g}"),
            "eta2": (ct.b2, f"b2 = {ct.b2:.3f}"),
        },
    )


def plot_ratios(runs, path: str | Path, title: str = "Transmission ratios") -> Path:
    """alpha_x [m/rad], beta_z [1] and cos(phi) [1] against time [s]."""
    return _panels(
        runs,
        path,
        title,
        [
            ("alpha_x", "alpha_x [m/rad]", 1.0),
            ("beta_z", "beta_z [1]", 1.0),
            ("cos_phi", "cos(phi) [1]", 1.0),
        ],
    )


def plot_collision(logs, config, path: str | Path, title: str = "Collision distances") -> Path:
    """The closest checked pair's signed distance [mm] against time [s], and each
    obstacle's (``plate``, ``self``) closest pair, against the safety distance; no line
    where nothing is within the influence distance."""
    c = config.controller.collision
    columns = logs.columns["collision"]
    data = logs["collision"]
    fig, ax = plt.subplots(1, 1, figsize=(8.0, 4.0))
    # After the five entries of COLLISION_LOG_NAMES: min_<group>, min_<group>_a, _b.
    groups = [columns[j][4:] for j in range(5, len(columns), 3)]
    for i, g in enumerate(groups):
        d = data[:, columns.index(f"min_{g}")]
        ax.plot(
            logs.time,
            1e3 * np.where(np.isfinite(d), d, np.nan),
            lw=1.0,
            color=_COLORS[i % len(_COLORS)],
            label=g,
        )
    ax.axhline(
        1e3 * c.safety_distance,
        color="r",
        ls="--",
        lw=1.0,
        label=f"safety distance {1e3 * c.safety_distance:g} mm",
    )
    ax.axhline(0.0, color="k", lw=0.8)
    if logs.time.size:
        ax.set_xlim(logs.time[0], logs.time[-1])
    state = "on" if c.enabled else "off (monitored only)"
    ax.set_title(f"{title}: rows {state}; influence distance {1e3 * c.influence_distance:g} mm")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("signed distance [mm]")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    return save_figure(fig, path)
