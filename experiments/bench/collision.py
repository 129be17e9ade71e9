"""What collision avoidance costs a tick (``redres bench``, "collision").

Measured, interleaved in one run (``timing.interleaved_samples``, the order reversed every
other round; wall and CPU time), per
closed-loop tick of the default task in kinematic mode, feed-forward on, 20 ticks per
call:

  * ``none`` -- no obstacle (the diagram has no collision evaluator);
  * ``far`` -- one ball at rest 3 m away: beyond the arm's reach for good, the
    evaluator's outputs are computed once (``CollisionEvaluator.never_near``) and the
    QP is solved without its collision block (``TaskQp.clear_program``);
  * ``far_moving`` -- the same ball moving (0.3 m along y_W at 2 rad/s): beyond the
    reach wherever it moves, the same;
  * ``reach`` -- a box (0.1 m) within the arm's reach, behind and above the shoulder,
    never within the influence distance: SceneGraph's distance query every tick, no
    pair, the QP without its collision block;
  * ``near_1``, ``near_5`` -- 1 and 5 balls 5 cm above the arm's links at the start
    (a row each, about, as long as the arm stays near);
  * ``self`` -- self-collision on with ``adjacent_links: 1`` (the PR2 model's links two
    joints apart are 6 to 53 mm apart at the start: rows);

and Drake's DiffIK call on the same task's consecutive ticks (``loops.diffik_benchmark``), the
unit of the ratios. The rows each case had (the summary's ``active_rows_max`` over a
short run) give the cost per active row: ``(near_5 - far) / (rows(near_5) - rows(far))``.
"""

from __future__ import annotations

import copy
import json

import numpy as np
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from redres.diagrams.arm import AddArmModel
from redres.diagrams.config import Config
from redres.diagrams.run import simulate
from redres.diagrams.scenario import resolve_scenario
from redres.experiments.bench.loops import ClosedLoop, closed_loop_trajectory, diffik_benchmark
from redres.experiments.bench.timing import interleaved_samples, sample_stats
from redres.experiments.provenance import provenance
from redres.systems.obstacles import ObstacleParameters
from redres.systems.plate_motion import PlateMotionParameters

__all__ = ["collision_benchmarks", "collision_configs", "collision_table", "collision_target_rows"]

#: The links the near balls sit above (5 cm from their collision shapes' tops).
_LINKS = (
    ("l_elbow_flex_link", (0.0, 0.0, 0.0)),
    ("l_upper_arm_roll_link", (0.2, 0.0, 0.0)),
    ("l_forearm_roll_link", (0.17, 0.0, 0.0)),
    ("l_wrist_flex_link", (0.0, 0.0, 0.0)),
    ("l_gripper_palm_link", (0.1, 0.0, 0.0)),
)


def _near_balls(config: Config, count: int) -> list[ObstacleParameters]:
    """``count`` balls (radius 0.03 m) 0.15 m above points of the arm's links at the
    start posture (the links' radii are 0.03 to 0.06 m: 6 to 9 cm apart)."""
    plant, _ = AddMultibodyPlantSceneGraph(DiagramBuilder(), 0.0)
    AddArmModel(plant, config.arm)
    plant.Finalize()
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(config.arm.initial_positions, float))
    balls = []
    for name, p_BQ in _LINKS[:count]:
        X_WB = plant.EvalBodyPoseInWorld(context, plant.GetBodyByName(name))
        p = X_WB @ np.asarray(p_BQ) + np.array([0.0, 0.0, 0.15])
        balls.append(ObstacleParameters(f"ball_{name}", "sphere", [0.03], list(p)))
    return balls


def collision_configs() -> dict[str, Config]:
    """The configurations of the module docstring."""
    base = Config()
    base.controller.feedforward = True
    configs = {"none": base}
    far = copy.deepcopy(base)
    far.obstacles = [ObstacleParameters("far", "sphere", [0.05], [3.0, 3.0, 3.0])]
    configs["far"] = far
    moving = copy.deepcopy(far)
    moving.obstacles[0].motion = PlateMotionParameters([0.0, 0.3, 0.0], [0.0, 0.0, 0.0], 2.0)
    configs["far_moving"] = moving
    reach = copy.deepcopy(base)
    reach.obstacles = [ObstacleParameters("behind", "box", [0.1, 0.1, 0.1], [-0.4, 0.0, 1.2])]
    configs["reach"] = reach
    for count in (1, 5):
        near = copy.deepcopy(base)
        near.obstacles = _near_balls(base, count)
        configs[f"near_{count}"] = near
    self_ = copy.deepcopy(base)
    self_.controller.collision.self_collision = True
    self_.controller.collision.adjacent_links = 1
    self_.controller.collision.safety_distance = 0.005
    configs["self"] = self_
    return configs


def _per_round(samples: dict, cases) -> dict:
    """Each round's time over the same round's no-obstacle time: {case: stats}."""
    base = np.asarray(samples["collision/none"])
    return {
        k: sample_stats(np.asarray(samples[f"collision/{k}"]) / base) for k in cases if k != "none"
    }


def collision_benchmarks(count: int, rounds: int, ticks: int = 20) -> dict:
    """``{"tick_us": {case: stats}, "tick_cpu_us": {case: stats}, "diffik_tick_us",
    "ratio_vs_diffik": {case: ...}, "ratio_vs_none": {case: ...},
    "ratio_vs_none_per_round": {case: stats}, "cpu_ratio_vs_none_per_round": {case:
    stats}, "rows": {case: active_rows_max}, "per_row_us"}`` (wall time unless named
    cpu)."""
    configs = collision_configs()
    benchmarks = {f"collision/{k}": ClosedLoop(ticks, c) for k, c in configs.items()}
    benchmarks["collision/diffik"] = diffik_benchmark(closed_loop_trajectory(count))
    wall, cpu = interleaved_samples(benchmarks, count, rounds, alternate=True)
    ticks_us = {k: sample_stats(wall[f"collision/{k}"]) for k in configs}
    diffik = sample_stats(wall["collision/diffik"])
    rows = {}
    for k, c in configs.items():
        short = copy.deepcopy(c)
        short.simulation.duration = ticks * count * c.control_period
        collision = simulate(resolve_scenario(short)).summary.collision
        rows[k] = collision["active_rows_max"] if collision else 0
    none = ticks_us["none"]["median"]
    drows = rows["near_5"] - rows["far"]
    per_row = (ticks_us["near_5"]["median"] - ticks_us["far"]["median"]) / drows if drows else None
    return {
        "tick_us": ticks_us,
        "tick_cpu_us": {k: sample_stats(cpu[f"collision/{k}"]) for k in configs},
        "diffik_tick_us": diffik,
        "ratio_vs_diffik": {k: v["median"] / diffik["median"] for k, v in ticks_us.items()},
        "ratio_vs_none": {k: v["median"] / none for k, v in ticks_us.items()},
        # Each round's time over the same round's no-obstacle time: {median, p10, p90}
        # (on a shared machine steadier than the ratio of medians), wall and CPU time.
        "ratio_vs_none_per_round": _per_round(wall, configs),
        "cpu_ratio_vs_none_per_round": _per_round(cpu, configs),
        "rows": rows,
        "per_row_us": per_row,
    }


_CASES = {
    "none": "no obstacle",
    "far": "one ball at rest 3 m away (no pair near)",
    "far_moving": "one ball moving 3 m away (no pair near)",
    "reach": "a box within the arm's reach, never within the influence distance",
    "near_1": "1 ball near the arm",
    "near_5": "5 balls near the arm",
    "self": "self-collision, adjacent_links 1",
}


def collision_table(data: dict) -> list[str]:
    """bench.md's lines for ``collision_benchmarks``' figures."""
    lines = [
        "",
        "Collision avoidance: the closed-loop kinematic simulation per control tick "
        "(feed-forward, 20 ticks a call, interleaved), rows = the summary's active_rows_max:",
        "",
        "| case | rows | median [us] | p10 | p90 | / no obstacle | / DiffIK |",
        "|---|---|---|---|---|---|---|",
    ]
    if "provenance" in data:  # a section measured on its own (``__main__`` below)
        p = data["provenance"]
        lines[2:2] = [
            f"(This section measured on its own, {p['date']} at commit {p['commit'][:10]}"
            f"{' (dirty)' if p['dirty'] else ''}: `python -m redres.experiments.bench.collision`"
            f", {data.get('configurations', '?')} calls x {data.get('rounds', '?')} rounds.)",
            "",
        ]
    for key, what in _CASES.items():
        if key not in data["tick_us"]:  # (a bench.json of before the case)
            continue
        st = data["tick_us"][key]
        lines.append(
            f"| {what} | {data['rows'][key]} | {st['median']:.1f} | {st['p10']:.1f} | "
            f"{st['p90']:.1f} | {data['ratio_vs_none'][key]:.2f} | "
            f"{data['ratio_vs_diffik'][key]:.2f} |"
        )
    d = data["diffik_tick_us"]
    lines.append(
        f"| Drake DoDifferentialInverseKinematics | | {d['median']:.1f} | {d['p10']:.1f} | "
        f"{d['p90']:.1f} | | 1 |"
    )
    for key, clock in (("ratio_vs_none_per_round", "wall"), ("cpu_ratio_vs_none_per_round", "CPU")):
        if key not in data:
            continue
        lines += [
            "",
            f"* each round's tick over the same round's no-obstacle tick, {clock} time "
            "(median, p10-p90): "
            + "; ".join(
                f"{_CASES[k].split(' (')[0]} {v['median']:.2f}x ({v['p10']:.2f}-{v['p90']:.2f})"
                for k, v in data[key].items()
                if k in _CASES
            ),
        ]
    if data["per_row_us"] is not None:
        lines += [
            "",
            f"* per active row (5 balls against the far one): {data['per_row_us']:.1f} us",
        ]
    return lines


def collision_target_rows(data: dict) -> list[str]:
    """docs/benchmarks.md's rows of the targets table for ``collision_benchmarks``'
    figures (the target: obstacles far away within 10 % of no obstacle)."""
    r = data.get("ratio_vs_none_per_round")
    c = data.get("cpu_ratio_vs_none_per_round")
    if not r or not c:
        return []

    def measured(k: str) -> str:
        return (
            f"{c[k]['median']:.2f}x in CPU time (p10-p90 {c[k]['p10']:.2f}-{c[k]['p90']:.2f}), "
            f"{r[k]['median']:.2f}x in wall time (ratio of medians "
            f"{data['ratio_vs_none'][k]:.2f}x)"
        )

    far = "; ".join(f"{_CASES[k].split(' (')[0]}: {measured(k)}" for k in ("far", "far_moving"))
    rows = [f"| the tick with obstacles far away within 1.10x the tick without | {far} |"]
    if "reach" in r:
        rows.append(
            "| (beyond the target: an obstacle within the arm's reach, never within the "
            f"influence distance) | {measured('reach')}: SceneGraph's distance query every "
            "tick |"
        )
    return rows


if __name__ == "__main__":
    # The section on its own, as the full bench runs it, with its provenance:
    #   python -m redres.experiments.bench.collision > collision.json
    section = collision_benchmarks(40, 8)
    section.update(provenance=provenance(), configurations=40, rounds=8)
    print(json.dumps(section, indent=1))
