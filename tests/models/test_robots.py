"""Published robots by configuration alone (example-robot-data): the official PR2 is our
PR2's kinematics, each shipped arm traces the curve with its tool pointing at the plate
(their start postures: tests/diagrams/test_start_configurations.py).

Notation: W world, E end-effector frame, T tool tip, C contact frame at the curve's
start (z_C the plate normal). Positions [m], angles [rad], eta0 [1].
"""

import json

import numpy as np
import pytest
from helpers import random_configurations, redres_in_process

from redres.diagrams.arm import (
    arm_kinematics,
    load_arm,
    start_tilt,
)
from redres.diagrams.config import Config, load_config
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.tracing import simulate
from redres.models import model_path
from redres.systems import measures
from redres.systems.lissajous_reference import lissajous_point

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow

ARM_CONFIGS = ["pr2_official.yaml", "panda.yaml", "xarm7.yaml"]


def _config(name: str | None) -> Config:
    return load_config(model_path(name)) if name else Config()


def _curve_start(config: Config):
    return lissajous_point(0.0, config.lissajous, config.X_WP)


# ------------------------------------------------------------ the official PR2
def test_the_official_pr2_has_our_pr2s_kinematics():
    ours = arm_kinematics(Config())
    loaded = load_arm(_config("pr2_official.yaml"))
    official, model = loaded.kin, loaded.model
    assert official.joint_names == ours.joint_names
    assert model.locked_positions["torso_lift_joint"] == 0.0
    # 23 joints held fixed: the torso, the head (2), the laser tilt, the right arm (7)
    # and both grippers (6 each, 4 of them mimics); the casters are fixed in pr2.urdf.
    assert official.plant.num_positions() == 7 and len(model.locked_positions) == 23
    np.testing.assert_allclose(official.chain.fixed, ours.chain.fixed, rtol=0, atol=1e-12)
    np.testing.assert_allclose(official.chain.axes, ours.chain.axes, rtol=0, atol=1e-12)
    for q in random_configurations(ours, 20, seed=3):
        a, b = official.evaluate(q), ours.evaluate(q)
        np.testing.assert_allclose(a.p_WT, b.p_WT, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.J, b.J, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.H, b.H, rtol=0, atol=1e-12)
    # pr2.urdf's shoulder pan limits are both 1.84e-6 rad lower (-0.714601836603 and
    # 2.285398163397 against -0.7146 and 2.2854); the other position limits are equal.
    for official_limit, our_limit in (
        (official.position_lower_limits, ours.position_lower_limits),
        (official.position_upper_limits, ours.position_upper_limits),
    ):
        np.testing.assert_allclose(official_limit, our_limit, rtol=0, atol=2e-6)
    # Its velocity limits are 0.6 times the nominal ones of method.md (ours): 2.088
    # against 3.48 rad/s for the pan. The task's joint rates stay far below either (at
    # most 0.011 rad/s over the default run's whole curve, measured).
    np.testing.assert_allclose(official.velocity_limits, 0.6 * ours.velocity_limits, rtol=1e-12)


def test_the_issues_first_call_works():
    """Kinematics alone (no SceneGraph: meshes not needed), the file as published, the
    torso as the base: every joint off the left arm held fixed."""
    from redres.models.descriptions import resolve_package_directory
    from redres.systems.kinematics import ArmKinematics

    pr2 = resolve_package_directory("pip:example-robot-data") / "robots/pr2_description/urdf"
    kin = ArmKinematics.from_file(
        pr2 / "pr2.urdf", "l_gripper_tool_frame", base_frame="torso_lift_link"
    )
    ours = ArmKinematics.from_file(
        model_path("pr2_left_arm.urdf"), "l_gripper_tool_frame", base_frame="torso_lift_link"
    )
    assert kin.plant.num_positions() == 7
    q = random_configurations(ours, 1, seed=1)[0]
    np.testing.assert_allclose(kin.evaluate(q).J, ours.evaluate(q).J, rtol=0, atol=1e-12)


def test_the_official_pr2_traces_the_curve_as_our_pr2():
    """Same task, same start: the tracking error, eta0, eta2 and the ratios agree."""
    runs = {}
    for name in (None, "pr2_official.yaml"):
        config = _config(name)
        config.simulation.duration = 3.0
        runs[name] = simulate(resolve_scenario(config)).summary
    ours, official = runs[None], runs["pr2_official.yaml"]
    assert official.model["meshes"]["left_out"] == 0 and official.warnings == ours.warnings
    for section in ("tracking_error_m", "eta0", "eta2", "alpha_x", "beta_z", "cos_phi"):
        for stat in ("min", "max", "mean", "initial", "final"):
            a, b = getattr(getattr(official, section), stat), getattr(getattr(ours, section), stat)
            assert a == pytest.approx(b, rel=1e-9, abs=1e-15), f"{section}.{stat}"


# --------------------------------------------------------------- every arm
@pytest.fixture(scope="module")
def traces(tmp_path_factory):
    """``redres trace`` of each shipped arm config, as a user runs it (3 s, no recording),
    in this process through the CLI's main(argv)."""
    out = {}
    for name in ARM_CONFIGS:
        folder = tmp_path_factory.mktemp(name.split(".")[0])
        proc = redres_in_process(
            None,
            "trace",
            "--config",
            f"models/{name}",
            "--duration",
            "3",
            "--no-record",
            "--out",
            folder / "run",
        )
        assert proc.returncode == 0, proc.stderr
        out[name] = json.loads((folder / "run" / "summary.json").read_text())
    return out


@pytest.mark.parametrize("name", ARM_CONFIGS)
def test_each_shipped_arm_traces_the_curve_within_its_bounds(traces, name):
    s = traces[name]
    c = s["config"]["controller"]
    assert s["complete"] and s["warnings"] == []
    assert s["solver"]["failures"] == 0 and s["solver"]["fallback_ticks"] == 0
    assert s["model"]["meshes"]["left_out"] == 0
    assert s["model"]["meshes"]["converted"] + s["model"]["meshes"]["from_cache"] > 0
    # The lag of a first-order tracker without feed-forward: |v_WC|max / k1 = 0.36 mm.
    assert s["tracking_error_m"]["max"] < 0.5e-3
    assert s["eta0"]["min"] >= c["b0"] and s["eta2"]["min"] >= c["b2"]
    # The commands as sent within the arm's limits, to the solver's tolerance (the
    # Panda's acceleration and jerk limits in models/panda.yaml; the others have none).
    limits, tolerance = s["command_limits"], c["solver"]["eps_rel"]
    assert limits["velocity"]["max_ratio"] <= 1.0 + tolerance
    for name, key in (("acceleration", "joint_acceleration_limit"), ("jerk", "joint_jerk_limit")):
        if c[key] is None:
            assert limits[name]["max_ratio"] is None
        else:
            assert limits[name]["max_ratio"] <= 1.0 + tolerance


@pytest.mark.parametrize("name", ["panda.yaml", "xarm7.yaml"])
def test_the_tool_points_at_the_plate(traces, name):
    """The hand's (flange's) approach axis z_E points down into the plate: z_T, which
    the cone keeps along the plate normal, is -z_E; and the posture solved for
    ``auto`` is in summary.json's config."""
    config = _config(name)
    q0 = np.array(traces[name]["config"]["arm"]["initial_positions"], dtype=float)
    assert config.arm.initial_positions == "auto" and q0.shape == (7,)
    kin = arm_kinematics(config)
    R_WT = kin.tool_pose(q0).rotation().matrix()
    R_WE = R_WT @ config.X_ET.rotation().matrix().T
    z_C = _curve_start(config).z_C
    assert R_WE[:, 2] @ z_C <= -np.cos(start_tilt(config) + 1e-6)
    eta0 = measures.manipulability(kin.evaluate(q0).J)
    assert traces[name]["eta0"]["initial"] == pytest.approx(eta0, rel=1e-9)
