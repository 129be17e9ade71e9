"""Fig. 7 where posture could matter, and the tolerance of Fig. 7's
bounds claim.

**The conditions.** In kinematic mode without feed-forward the tool lags the curve by
about |v_C| / k1 whatever the posture, so methods 0, 1 and 2 track alike. The conditions
here are those where the posture terms can act on tracking:

  * ``start.tool_offset_mm`` (not a configuration key, a condition kind of its own): every
    start posture moved so that the tool tip starts that many millimetres off the curve's
    start, in the plate's plane, across the curve's start tangent, its orientation kept
    (``offset_start``): a transient of time constant 1 / k1 that the tracking row closes
    while the posture terms push;
  * ``controller.k1`` (the tracking gain), ``controller.b0`` (the singular-region bound:
    a larger one makes the eta0 row act more often), ``controller.feedforward: true``
    (the lag removed: what is left is what the posture does), ``simulation.mode:
    dynamic`` (the joints tracked by Drake's InverseDynamicsController);
  * ``controller.w1`` x ``controller.w_alpha`` as a factorial (``ReproduceSettings.
    fig7_factorial``): the eta3 push grows with w_alpha and the tracking row gives way
    to it as w1 shrinks, so they act together through the tracking slack.

``fig7_paragraph`` says in plain words what the study supports about Fig. 7's tracking
claims, from the verdicts.

**The bounds' tolerance** (``bounds_tolerances``). A run's eta0 can sit below b0 without
the controller failing, for three causes, each giving an undershoot u [1]:

  1. *The solver*: the row holds to OSQP's ``eps_abs`` on its rate [1/s]; recovered at
     the row's rate k0 u, it leaves ``u_solver = eps_abs / k0``.
  2. *The slack*: the row ``g^T qdot + nu0 >= -k0 (eta0 - b0)`` (g = grad eta0) is
     relaxed by nu0 at the cost ``w0 nu0^2`` against ``qdot^T Q qdot`` (Q the joint
     velocity weight, diagonal q). Where the rest of the QP drives eta0 down at a rate v
     [1/s], the optimum leaves the share ``rho = q / (q + w0 |g|^2)`` of what the row must
     add undone (minimise ``q |x - x_nom|^2 + w0 nu^2`` subject to ``g^T x + nu = d``:
     ``nu = rho (d - g^T x_nom)``). Sliding along the bound (rate 0) this needs
     ``(1 - rho) k0 u = rho v``: ``u_slack = rho v / ((1 - rho) k0)``. The drift v is
     taken at most the row's own largest demand, ``k0 b0`` (what it asks from eta0 = 0):
     ``u_slack = rho b0 / (1 - rho)``. |g|^2 is the 10th percentile of |grad eta0|^2 over
     random postures with eta0 within a third of b0 (``grad_sq_near_bound``), so rho
     errs large.
  3. *The tick*: the row holds the rate at each tick (dt = 1 / control_rate) and the
     command is held over the tick; the rate drifts by ``a dt`` within it (a = d(rate)/dt),
     so each tick loses up to ``a dt^2 / 2``, which the next recovers at ``k0 u dt``:
     ``u_tick = a dt / (2 k0)``, with a at most ``v omega`` (omega the curve's angular rate,
     its top speed over its reach): ``u_tick = b0 omega dt / 2``.

``tolerance_eta0 = u_solver + u_slack + u_tick``, and the same for eta2 with k2, w2, b2
and |grad eta2|^2 = |J_w^T (z_T x z_C)|^2 at the cone's edge (|z_T x z_C| = sin(30 deg)).
On the runs of a default reproduction kept in tests/data/fig7_bounds_runs.json (which
tests/experiments/test_fig7.py holds the tolerance against) the worst eta0 undershoot
grows with Q and hardly with eps_abs: the slack's term. The drift it implies,
``v = k0 u (1 - rho) / rho`` with the rho above, stays a fraction of the ``k0 b0`` the
tolerance allows.
"""

from __future__ import annotations

import copy
import functools
import itertools
import math

import numpy as np

from redres.diagrams.config import Config, ConfigError
from redres.experiments.reproduce.claims import (
    DIRECTION_ONLY,
    INCONCLUSIVE,
    MARGIN_TRACKING,
    NEGLIGIBLE,
    NOT_COMPARABLE,
    OPPOSITE,
    REPRODUCED,
)

__all__ = [
    "FIG7_KEYS",
    "TOOL_OFFSET",
    "bounds_tolerances",
    "condition_config_params",
    "condition_starts",
    "fig7_conditions",
    "fig7_paragraph",
    "grad_sq_near_bound",
    "offset_start",
]

#: The condition "the tool starts this many mm off the curve" (not a configuration key).
TOOL_OFFSET = "start.tool_offset_mm"
#: The keys of the conditions where posture can act on tracking.
FIG7_KEYS = (
    TOOL_OFFSET,
    "controller.k1",
    "controller.b0",
    "controller.feedforward",
    "simulation.mode",
)
#: [s] How long the tool-offset conditions run: the transient (time constant 1 / k1 =
#: 0.2 s) and the lag after it, so that the rms tracking error is mostly the transient's.
TRANSIENT_S = 10.0
#: Random postures sampled for |grad eta|^2 near the bound, and the percentile taken.
GRAD_SAMPLES = 3000
GRAD_PERCENTILE = 10.0


def condition_name(params: dict) -> str:
    """A condition's name from its overrides (``base`` for none), e.g. ``w1=1000, k1=2``."""
    if not params:
        return "base"

    def one(k, v):
        k = k.split(".")[-1]
        return f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}"

    return ", ".join(one(k, v) for k, v in params.items())


def fig7_conditions(
    grid: dict, factorial: dict, transient_s: float = TRANSIENT_S
) -> dict[str, dict]:
    """Condition name -> overrides: each value of ``grid`` one at a time, then every
    combination of ``factorial``'s values (key -> values). The tool-offset conditions'
    runs last ``transient_s`` [s] (``simulation.duration`` in their overrides, not in
    their names): their rms is then the transient's, not the lag's over a long curve."""
    out = {}
    for key, values in grid.items():
        for v in values:
            out[condition_name({key: v})] = {key: v}
            if key == TOOL_OFFSET:
                out[condition_name({key: v})]["simulation.duration"] = float(transient_s)
    keys = list(factorial)
    for combo in itertools.product(*(factorial[k] for k in keys)) if keys else ():
        params = dict(zip(keys, combo, strict=True))
        out[condition_name(params)] = params
    return out


def condition_config_params(params: dict) -> dict:
    """The configuration keys of a condition's overrides (``TOOL_OFFSET`` left out)."""
    return {k: v for k, v in params.items() if k != TOOL_OFFSET}


def offset_start(config: Config, q0, offset_m: float, iterations: int = 50) -> np.ndarray:
    """``q0`` moved so that the tool tip is ``offset_m`` [m] from where it was (the
    curve's start), in the plate's plane, across the curve's start tangent (to its left;
    to its right where the joint limits forbid the left), with the tool's orientation
    kept (Gauss-Newton on the 6 x n J, least norm over the joints free to move);
    ConfigError when no posture within the joint limits does it to 1e-9 m."""
    for side in (1.0, -1.0):
        q = _offset(config, q0, side * offset_m, iterations)
        if q is not None:
            return q
    raise ConfigError(
        f"{TOOL_OFFSET} = {1e3 * offset_m:g}: no posture within the joint limits puts "
        "the tool that far off the curve's start from this start posture"
    )


def _offset(config: Config, q0, offset_m: float, iterations: int) -> np.ndarray | None:
    from redres.diagrams.arm import arm_kinematics
    from redres.diagrams.reference import resolve_reference

    kin = arm_kinematics(config)
    q = np.asarray(q0, dtype=float).copy()
    r0 = kin.evaluate(q)
    a = resolve_reference(config).point(0.0)
    z = np.asarray(a.z_C, float)
    t = np.asarray(a.v_WC, float).copy()
    t -= z * (z @ t)
    if np.linalg.norm(t) < 1e-15:
        t = config.X_WP.rotation().matrix()[:, 0]
    across = np.cross(z, t / np.linalg.norm(t))
    p_goal = r0.p_WT + offset_m * across
    R_goal = r0.R_WT
    lo, hi = kin.position_lower_limits, kin.position_upper_limits
    for _ in range(iterations):
        r = kin.evaluate(q)
        dp = p_goal - r.p_WT
        R_err = R_goal @ r.R_WT.T
        w = 0.5 * np.array(
            [R_err[2, 1] - R_err[1, 2], R_err[0, 2] - R_err[2, 0], R_err[1, 0] - R_err[0, 1]]
        )
        if np.linalg.norm(dp) < 1e-10 and np.linalg.norm(w) < 1e-10:
            break
        # Least norm over the joints free to move; a joint the step would take past a
        # limit is held there and the step solved again without it.
        free = np.ones(q.size, bool)
        for _ in range(q.size):
            dq = np.zeros(q.size)
            dq[free] = np.linalg.lstsq(r.J[:, free], np.concatenate([dp, w]), rcond=None)[0]
            out = free & ((q + dq < lo) | (q + dq > hi))
            if not out.any():
                break
            free &= ~out
        q = np.clip(q + dq, lo, hi)
    r = kin.evaluate(q)
    if np.linalg.norm(p_goal - r.p_WT) > 1e-9 or not kin.within_limits(q):
        return None
    return q


def condition_starts(config: Config, params: dict, starts: list) -> list:
    """The start postures of a condition: ``starts``, moved off the curve for
    ``TOOL_OFFSET`` [mm]."""
    mm = params.get(TOOL_OFFSET)
    if mm is None:
        return list(starts)
    if not isinstance(mm, (int, float)) or not 0.0 < mm <= 100.0:
        raise ConfigError(f"{TOOL_OFFSET} = {mm!r}: must be in (0, 100] mm")
    return [offset_start(config, q0, 1e-3 * mm) for q0 in starts]


# ------------------------------------------------------------ the bounds' tolerance
@functools.lru_cache(maxsize=16)
def _grad_sq(arm_yaml: str, b0: float, b2: float, seed: int) -> tuple[float, float]:
    import yaml

    from redres.diagrams.arm import arm_kinematics
    from redres.diagrams.config import config_from_data
    from redres.systems.measures import manipulability, manipulability_gradient

    config = config_from_data({"arm": yaml.safe_load(arm_yaml)}, "bounds tolerance")
    kin = arm_kinematics(config)
    lo, hi = kin.position_lower_limits, kin.position_upper_limits
    lo = np.where(np.isfinite(lo), lo, -np.pi)
    hi = np.where(np.isfinite(hi), hi, np.pi)
    rng = np.random.default_rng(seed)
    g0, g2 = [], []
    sin_edge = math.sqrt(max(0.0, 1.0 - min(1.0, b2) ** 2))
    for _ in range(GRAD_SAMPLES):
        q = rng.uniform(lo, hi)
        r = kin.evaluate(q)
        u = rng.normal(size=3)
        u -= r.R_WT[:, 2] * (r.R_WT[:, 2] @ u)
        g2.append(float(np.sum((r.J[3:].T @ (sin_edge * u / np.linalg.norm(u))) ** 2)))
        e = manipulability(r.J)
        if abs(e - b0) <= b0 / 3:
            g = manipulability_gradient(r.J, r.H)
            g0.append(float(g @ g))
    if len(g0) < 10:
        raise ConfigError(
            f"controller.b0 = {b0:g}: fewer than 10 of {GRAD_SAMPLES} random postures have "
            "eta0 within a third of it; the bounds' tolerance cannot be derived"
        )
    return float(np.percentile(g0, GRAD_PERCENTILE)), float(np.percentile(g2, GRAD_PERCENTILE))


def grad_sq_near_bound(config: Config, seed: int = 0) -> tuple[float, float]:
    """|grad eta0|^2 near b0 and |grad eta2|^2 at the cone's edge: the 10th percentiles
    over ``GRAD_SAMPLES`` random postures (cached per arm and bounds)."""
    import yaml

    from redres.diagrams.config import config_to_dict

    arm = yaml.safe_dump(config_to_dict(config)["arm"])
    c = config.controller
    return _grad_sq(arm, float(c.b0), float(c.b2), seed)


def _row(eps, k, b, q, w, g_sq, dt, omega) -> dict:
    rho = q / (q + w * g_sq)
    solver = eps / max(k, 1e-12)
    slack = rho * abs(b) / (1.0 - rho)
    tick = abs(b) * omega * dt / 2.0
    return {
        "solver": solver,
        "slack": slack,
        "tick": tick,
        "rho": rho,
        "grad_sq": g_sq,
        "tolerance": solver + slack + tick,
    }


def bounds_tolerances(config: Config, grad_sq: tuple[float, float] | None = None) -> dict:
    """The bounds b0, b2 and their tolerances (module docstring: solver + slack + tick),
    with each term in ``derivation``. ``grad_sq``: |grad eta0|^2, |grad eta2|^2 (default:
    ``grad_sq_near_bound``)."""
    from redres.diagrams.reference import resolve_reference

    c = config.controller
    g0, g2 = grad_sq if grad_sq is not None else grad_sq_near_bound(config)
    q = float(np.max(np.atleast_1d(c.joint_velocity_weight)))
    speed, reach = resolve_reference(config).speed_and_reach()
    omega = speed / reach if reach > 0 else 0.0
    dt = 1.0 / c.control_rate
    eta0 = _row(c.solver.eps_abs, c.k0, c.b0, q, c.w0, g0, dt, omega)
    eta2 = _row(c.solver.eps_abs, c.k2, c.b2, q, c.w2, g2, dt, omega)
    return {
        "b0": c.b0,
        "b2": c.b2,
        "tolerance_eta0": eta0["tolerance"],
        "tolerance_eta2": eta2["tolerance"],
        "derivation": {
            "eta0": eta0,
            "eta2": eta2,
            "dt_s": dt,
            "omega_rad_s": omega,
            "joint_velocity_weight": q,
        },
    }


def tolerance_text(bounds: dict) -> str:
    """One sentence: the tolerances and their terms."""
    d = bounds.get("derivation")
    if not d:
        return (
            "The tolerances are OSQP's eps_abs over k (a reproduce.json written before they "
            "were derived)."
        )
    parts = []
    for row, k in (("eta0", "k0"), ("eta2", "k2")):
        t = d[row]
        parts.append(
            f"{row}: {t['tolerance']:.2e} = {t['solver']:.1e} (solver, eps_abs / {k}) + "
            f"{t['slack']:.1e} (slack: rho = {t['rho']:.2e} of the drift, |grad|^2 = "
            f"{t['grad_sq']:.2e}) + {t['tick']:.1e} (one tick, dt = {d['dt_s']:g} s)"
        )
    return (
        "Tolerances (derived in experiments/reproduce/fig7.py: what the solver, the slack and "
        "the tick leave undone): " + "; ".join(parts) + "."
    )


# ------------------------------------------------------------ the plain-words paragraph
_WORDS = {
    REPRODUCED: "tracks better than method 0 (reproduced)",
    DIRECTION_ONLY: "tracks better, by another size than the paper's (direction only)",
    NEGLIGIBLE: f"tracks within ±{100 * MARGIN_TRACKING:g} % of method 0 (negligible)",
    OPPOSITE: "tracks worse than method 0 (opposite)",
    INCONCLUSIVE: "is undecided (inconclusive)",
    NOT_COMPARABLE: "has too few usable starts (not comparable)",
}


def _is_fig7(params: dict, factorial_keys: tuple = ("controller.w1", "controller.w_alpha")):
    return any(k in FIG7_KEYS for k in params) or all(k in params for k in factorial_keys)


def _pct(e: dict | None) -> str:
    if not e or not e.get("relative") or e["relative"].get("mean") is None:
        return "n/a"
    r = e["relative"]
    ci = r.get("ci95")
    text = f"{100 * r['mean']:+.3g} %"
    return text + (f" [{100 * ci[0]:+.3g}, {100 * ci[1]:+.3g}]" if ci else "")


def fig7_paragraph(data: dict) -> list[str]:
    """What the conditions study supports about Fig. 7's tracking claims, in plain words,
    from the verdicts of ``fig7_tracking_method_1`` and ``_2`` in each condition."""
    study = data["conditions"]["claims"]
    conditions = data["data"]["conditions"]
    posture = [n for n, p in conditions.items() if _is_fig7(p)]
    lines = ["**What the study supports about Fig. 7's tracking claims.**"]
    if not posture:
        lines[0] += (
            " The conditions where posture can act on tracking (the tool starting off the "
            "curve, k1, b0, feed-forward, dynamic mode, w1 × w_alpha) were not run here "
            "(`redres reproduce --full` runs them)."
        )
    supported = {}
    for m in ("1", "2"):
        s = study.get(f"fig7_tracking_method_{m}")
        if s is None:
            continue
        by = {}
        for name, v in s["verdicts"].items():
            by.setdefault(v, []).append(name)
        n = len(s["verdicts"])
        better = by.get(REPRODUCED, []) + by.get(DIRECTION_ONLY, [])
        supported[m] = better
        if set(by) == {NEGLIGIBLE}:
            lines.append(
                f"Method {m} tracks within ±{100 * MARGIN_TRACKING:g} % of method 0's rms in "
                f"all {n} conditions "
                "(negligible everywhere): the posture terms leave tracking as it is; the "
                f"study supports 'method {m} tracks like method 0', not 'better'."
            )
            continue
        parts = []
        for v in (REPRODUCED, DIRECTION_ONLY, OPPOSITE, NEGLIGIBLE, INCONCLUSIVE, NOT_COMPARABLE):
            names = by.get(v, [])
            if not names:
                continue
            if v == NEGLIGIBLE:  # the names only: there are many, and their size is nil
                shown = "; ".join(names)
            else:
                shown = "; ".join(f"{x} ({_pct(s['effects'].get(x))})" for x in names)
            parts.append(f"{_WORDS[v]} in {len(names)} of {n}: {shown}")
        lines.append(f"Method {m} " + "; ".join(parts) + ".")
    if supported:
        if not any(supported.values()):
            lines.append(
                "So no condition of this study reproduces Fig. 7's claim that methods 1 and 2 "
                "track better than method 0; where posture can act on tracking ("
                + ("; ".join(posture) if posture else "not run")
                + "), the verdicts are as listed."
            )
        else:
            where = sorted({x for v in supported.values() for x in v})
            in_posture = [x for x in where if x in posture]
            lines.append(
                "So Fig. 7's tracking claim is supported only in: "
                + "; ".join(where)
                + (
                    f" ({len(in_posture)} of them where posture can act on tracking)."
                    if posture
                    else "."
                )
            )
    return [" ".join(lines)]


def with_duration(config: Config, duration: float | None) -> Config:
    """``config`` with ``simulation.duration`` at most ``duration`` [s] (None: as is)."""
    if duration is None or duration >= config.simulation.duration:
        return config
    c = copy.deepcopy(config)
    c.simulation.duration = float(duration)
    return c
