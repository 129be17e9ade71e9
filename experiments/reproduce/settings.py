"""What a ``redres reproduce`` runs: the static climbs, the methods, the settings of the
default run and of ``--full``, and what the default leaves to ``--full``."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field

from redres.diagrams.config import Config
from redres.experiments.compare import label
from redres.experiments.reproduce.fig7 import TOOL_OFFSET, condition_name

__all__ = [
    "CLIMBS",
    "DEFAULT",
    "FULL",
    "METHODS",
    "ReproduceSettings",
    "climb_key",
    "condition_name",
    "left_to_full",
]

#: The static climbs: (measure, gradient[, the reading of the numeric method]).
CLIMBS = (
    ("eta0", "analytic"),
    ("eta0", "numeric"),
    ("alpha_x", "analytic"),
    ("alpha_z", "analytic"),
    ("beta_z", "analytic"),
    # Fig. 4's other readings of "a fixed step size of 0.01" (optimize.NUMERIC_METHODS).
    ("eta0", "numeric", "fixed_step"),
    ("eta0", "numeric", "coordinate"),
)
#: The readings of Fig. 4 compared in the report: climb key -> what it is.
FIG4_READINGS = {
    "eta0_analytic": "analytic gradient, climb",
    "eta0_numeric": "forward differences, climb",
    "eta0_fixed_step": "forward differences, fixed steps of 0.01 rad",
    "eta0_coordinate": "no gradient, one joint by +-0.01 rad",
}
#: The precise solver setting as one condition (OsqpSettings.precise()).
PRECISE_SOLVER = {
    "controller.solver.eps_abs": 1e-7,
    "controller.solver.eps_rel": 1e-7,
    "controller.solver.max_iter": 20000,
    "controller.solver.polishing": True,
    "controller.solver.check_termination": 1,
}
#: The PR2's wrist centre (where its wrist axes meet), as a measure point.
WRIST_CENTRE = "l_wrist_roll_link"
#: The peers users would weigh, run beside the paper's methods as
#: illustration (no claim reads them): Drake's DifferentialInverseKinematicsSystem and,
#: when the ``peers`` extra is installed, pink.
PEERS = ("diffik_system", *(("pink",) if importlib.util.find_spec("pink") else ()))
#: The methods of the tracing runs from the default start (compare/): the paper's
#: three, Drake's DiffIK and the peers.
METHODS = (0, 1, 2, "diffik", *PEERS)
#: The methods run from the random starts (starts/): the paper's three and DiffIK. The
#: peers from random starts are docs/peers' comparison (`redres compare --starts`): here
#: they would add a quarter to the default reproduction's time.
STARTS_METHODS = (0, 1, 2, "diffik")
CONDITION_METHODS = (0, 1, 2)
#: The paper's start posture (Fig. 2) as a condition.
PAPER_START = {"arm.start_eta0": 0.023}


@dataclass
class ReproduceSettings:
    """How much runs: the default (minutes on 2 cores) or ``--full`` (the whole curve,
    more starts and a finer grid; where a cluster pays off)."""

    starts: int = 20  # random start postures of the main verdicts
    starts_duration: float | None = 60.0  # [s] each; None: the config's (a whole curve)
    climb_starts: int = 10  # the first of them also climb (Figs. 2, 4, 5)
    climb_iterations: int = 20000  # a climb's cap (reported when reached)
    condition_starts: int = 6  # starts per condition of the conditions study
    #: One parameter changed at a time around the defaults: key -> values.
    grid: dict = field(
        default_factory=lambda: {
            "controller.w1": [1e3, 1e5],
            "controller.joint_velocity_weight": [100.0, 1e4],
            "controller.w_alpha": [20.0, 2000.0],
            "controller.formulation": ["force"],
        }
    )
    paper_start: bool = True  # the condition "start posture at the paper's eta0 = 0.023"
    #: Frames of the model the measures are taken at, one condition each (skipped when the
    #: arm has no such frame); with ``measure_point_force`` also in the force formulation.
    measure_points: tuple = (WRIST_CENTRE,)
    measure_point_force: bool = False
    precise_solver: bool = True  # the condition "solver=precise" (PRECISE_SOLVER)
    # Fig. 7 where posture could matter (``fig7``): one at a time, key -> values
    # (TOOL_OFFSET [mm] included), and a factorial (every combination of the values).
    fig7_grid: dict = field(default_factory=dict)
    fig7_factorial: dict = field(default_factory=dict)
    #: [s] the conditions' runs (the base among them) last this long; None: as the starts.
    condition_duration: float | None = None
    #: Whether the conditions study runs at all (the default's: ``--conditions``).
    conditions: bool = True
    #: The methods run from the random starts (DiffIK there is illustration only).
    starts_methods: tuple = STARTS_METHODS
    #: [s] the runs from the default start (compare/); None: the config's (a whole curve).
    compare_duration: float | None = None


#: The README's main command, within 5 minutes on 2 cores: every claim judged by the same
#: rule on fewer starts (12 of 60 s; the first 10 also climb), the methods from the
#: default start over 60 s; DiffIK from the random starts (illustration, no claim reads
#: it) and the conditions study (``--conditions``: the grid below, 6 starts each; of
#: Fig. 7's conditions the tool starting 5 mm off the curve) are left out, the largest
#: shares of a run's time with the climbs (reproduce.json's ``settings.estimated``
#: gives each job kind's). The precise-solver condition is --full's.
DEFAULT = ReproduceSettings(
    starts=12,
    climb_starts=10,
    precise_solver=False,
    fig7_grid={TOOL_OFFSET: [5.0]},
    conditions=False,
    starts_methods=(0, 1, 2),
    compare_duration=60.0,
)
FULL = ReproduceSettings(
    starts=20,
    starts_duration=None,
    climb_starts=20,
    climb_iterations=50000,
    condition_starts=10,
    grid={
        "controller.w1": [1e3, 1e4, 1e5, 1e6],
        "controller.joint_velocity_weight": [10.0, 100.0, 1e4, 1e5],
        "controller.w_alpha": [2.0, 20.0, 2000.0, 20000.0],
        "controller.formulation": ["force"],
    },
    measure_point_force=True,
    fig7_grid={
        TOOL_OFFSET: [5.0],
        "controller.k1": [1.0, 20.0],
        "controller.b0": [0.06],
        "controller.feedforward": [True],
        "simulation.mode": ["dynamic"],
    },
    fig7_factorial={"controller.w1": [1e3, 1e5], "controller.w_alpha": [20.0, 2000.0]},
    conditions=True,
    starts_methods=STARTS_METHODS,
    # A third of the curve (628.3 s / 3), so that --full stays within about 2 h on 2
    # cores (cost.estimate; a --full run's estimate: its reproduce.json).
    condition_duration=209.4,
)
#: The conditions study's own base runs (at ``condition_duration``, when it is shorter
#: than the starts'), under this name in reproduce.json's runs.
STUDY_BASE = "base (conditions' duration)"


def climb_key(measure: str, gradient: str, method: str = "climb") -> str:
    return f"{measure}_{gradient}" if method == "climb" else f"{measure}_{method}"


def left_to_full(settings: ReproduceSettings, config: Config, runs_config: Config) -> list[str]:
    """What a run of ``settings`` leaves to ``--full`` (``FULL``), one phrase each (empty
    for ``--full`` itself)."""
    out = []
    starts_s = runs_config.simulation.duration
    if settings.starts < FULL.starts:
        out.append(f"{FULL.starts} random starts ({settings.starts} here)")
    if FULL.starts_duration is None and settings.starts_duration is not None:
        out.append(f"tracing runs from the starts over the whole curve ({starts_s:g} s here)")
    if settings.climb_starts < FULL.climb_starts:
        out.append(f"climbs from {FULL.climb_starts} starts ({settings.climb_starts} here)")
    if settings.climb_iterations < FULL.climb_iterations:
        cap = settings.climb_iterations
        out.append(f"a climb's cap of {FULL.climb_iterations} steps ({cap} here)")
    if settings.compare_duration is not None and FULL.compare_duration is None:
        out.append(
            "the runs from the default start (Figs. 6-8's pictures) over the whole curve "
            f"({config.simulation.duration:g} s here)"
        )
    missing = [k for k in FULL.starts_methods if k not in settings.starts_methods]
    if missing:
        out.append(f"{', '.join(label(k) for k in missing)} from the random starts (illustration)")
    if not settings.conditions:
        out.append(
            "the conditions study and the claims in the force formulation "
            "(`--conditions` runs the default's grid)"
        )
    elif settings.grid != FULL.grid or settings.fig7_grid != FULL.fig7_grid:
        out.append("the conditions study's finer grid and Fig. 7's posture conditions")
    if settings.conditions and not settings.precise_solver:
        out.append("the precise solver's condition")
    return out
