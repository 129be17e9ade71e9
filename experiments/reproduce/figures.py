"""The figures of REPORT.md, drawn from reproduce.json's data: each claim's effect per
condition (conditions/<claim>.png) and Fig. 4's readings (climbs/fig4_readings.png)."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from redres.experiments.plots import save_figure
from redres.experiments.reproduce.claims import (
    DIRECTION_ONLY,
    INCONCLUSIVE,
    NEGLIGIBLE,
    NOT_COMPARABLE,
    NOT_REPRODUCED,
    OPPOSITE,
    PAPER,
    REPRODUCED,
)
from redres.experiments.reproduce.judge import fig4_finals
from redres.experiments.reproduce.settings import FIG4_READINGS

__all__ = ["draw_fig4_readings", "draw_condition_figure", "report_pictures"]


def report_pictures(out: Path, data: dict) -> dict[str, Callable[[], Path]]:
    """Every figure of the report (its name in ``out`` -> what draws it): one per claim
    of the conditions study (none when it did not run), Fig. 4's readings (when a
    condition climbed them)."""
    pictures = {}
    if data["settings"].get("conditions", True):
        for key in data["conditions"]["claims"]:
            pictures[f"conditions/{key}.png"] = lambda key=key: draw_condition_figure(
                out, data, key
            )
    if fig4_finals(data):
        pictures["climbs/fig4_readings.png"] = lambda: draw_fig4_readings(out, data)
    return pictures


_COLOURS = {
    REPRODUCED: "tab:green",
    DIRECTION_ONLY: "tab:olive",
    NEGLIGIBLE: "tab:blue",
    OPPOSITE: "tab:red",
    NOT_REPRODUCED: "tab:orange",
    INCONCLUSIVE: "0.55",
    NOT_COMPARABLE: "0.8",
}


def draw_condition_figure(out: Path, data: dict, key: str) -> Path:
    """conditions/<key>.png: the claim's effect (95 % interval) in each condition,
    coloured by its verdict."""
    import matplotlib.pyplot as plt

    study = data["conditions"]["claims"][key]
    names = list(study["verdicts"])
    fig, ax = plt.subplots(figsize=(max(5.0, 0.9 * len(names) + 2), 3.4))
    for x, name in enumerate(names):
        e = study["effects"][name]
        colour = _COLOURS[study["verdicts"][name]]
        if e is None or e["mean"] is None:
            continue
        if key != "fig8_weight_ratio" and e.get("relative", {}).get("mean") is not None:
            e = e["relative"]
        if e["ci95"] is not None:
            ax.plot([x, x], e["ci95"], color=colour, lw=3)
        ax.plot(x, e["mean"], "o", color=colour, ms=6)
    ax.axhline(0.0 if key != "fig8_weight_ratio" else 0.15, color="k", lw=0.8, ls="--")
    ax.set_xticks(range(len(names)), names, rotation=30, ha="right", fontsize=8)
    what = "value" if key == "fig8_weight_ratio" else "relative effect"
    ax.set_title(f"{key}: {what} and 95 % interval per condition", fontsize=10)
    handles = [plt.Line2D([], [], color=c, marker="o", lw=3, label=v) for v, c in _COLOURS.items()]
    ax.legend(handles=handles, fontsize=7, loc="best")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    (out / "conditions").mkdir(parents=True, exist_ok=True)
    return save_figure(fig, out / "conditions" / f"{key}.png")


def draw_fig4_readings(out: Path, data: dict) -> Path:
    """climbs/fig4_readings.png: the final eta0 of each reading of Fig. 4, a panel per
    condition that climbed them (``report_pictures`` lists it when one did)."""
    import matplotlib.pyplot as plt

    finals = fig4_finals(data)
    fig, axes = plt.subplots(1, len(finals), figsize=(5.5 * len(finals), 3.6), squeeze=False)
    for ax, (name, f) in zip(axes[0], finals.items(), strict=True):
        values = np.concatenate([np.asarray(v) for v in f.values()])
        bins = np.linspace(values.min(), values.max() + 1e-9, 25)
        for k, what in FIG4_READINGS.items():
            ax.hist(f[k], bins=bins, histtype="step", lw=2, label=what)
        ax.axvline(PAPER["fig4_eta0_analytic"], color="k", ls="--", lw=0.8)
        ax.axvline(PAPER["fig4_eta0_numeric"], color="k", ls=":", lw=0.8)
        ax.set_xlabel("final eta0 (dashed: the paper's analytic, dotted: its numeric)")
        ax.set_ylabel("starts")
        ax.set_title(f"Fig. 4's readings, {name} ({len(f['eta0_analytic'])} starts)", fontsize=9)
        ax.legend(fontsize=7)
    fig.tight_layout()
    (out / "climbs").mkdir(parents=True, exist_ok=True)
    return save_figure(fig, out / "climbs" / "fig4_readings.png")
