"""Start postures (diagrams/start_configurations.py, through ``diagrams.arm``):
``initial_positions: auto`` is the least singular posture found on the curve's start,
``start_eta0`` reaches the paper's eta0 = 0.023 nearest the given posture, and the
solved posture is written to summary.json.

Notation: W world, T tool tip, C contact frame at the curve's start (z_C the plate
normal). Positions [m], angles [rad], eta0 [1].
"""

import copy
import json

import numpy as np
import pytest

from redres.diagrams.arm import START_ETA0_TOLERANCE, arm_kinematics, start_posture, start_tilt
from redres.diagrams.config import Config, load_config
from redres.diagrams.start_configurations import seed_box, solve_start_configuration
from redres.models import model_path
from redres.systems import measures
from redres.systems.lissajous_reference import lissajous_point

#: IK from several seeds and a CLI run: out of the fast loop.
pytestmark = pytest.mark.slow


def _config(name: str | None) -> Config:
    return load_config(model_path(name)) if name else Config()


def _curve_start(config: Config):
    return lissajous_point(0.0, config.lissajous, config.X_WP)


def _check_on_the_curve_start(config, kin, q):
    reference = _curve_start(config)
    X_WT = kin.tool_pose(q)
    assert np.linalg.norm(X_WT.translation() - reference.p_WC) <= 1e-5  # [m]
    tilt = np.arccos(np.clip(X_WT.rotation().matrix()[:, 2] @ reference.z_C, -1.0, 1.0))
    assert tilt <= start_tilt(config) + 1e-6
    assert kin.within_limits(q)


@pytest.mark.parametrize("name", [None, "panda.yaml", "xarm7.yaml"])
def test_auto_start_is_the_least_singular_posture_found(name):
    config = _config(name)
    config.arm.initial_positions = "auto"
    kin = arm_kinematics(config)
    q = start_posture(config, kin)
    _check_on_the_curve_start(config, kin, q)
    eta0 = measures.manipulability(kin.evaluate(q).J)
    # Postures nearest other random seeds, with the same constraints, are more singular.
    reference = _curve_start(config)
    rng = np.random.default_rng(12345)
    lower, upper = seed_box(kin)
    others = []
    for _ in range(6):
        q_other, ok = solve_start_configuration(
            kin,
            reference.p_WC,
            reference.z_C,
            rng.uniform(lower, upper),
            max_tilt=start_tilt(config),
        )
        if ok:
            others.append(measures.manipulability(kin.evaluate(q_other).J))
    assert others and eta0 >= max(others)


def test_start_at_the_papers_eta0_on_our_pr2():
    """The paper's Fig. 2 starts at eta0 = 0.023."""
    config = Config()
    config.arm.start_eta0 = 0.023
    kin = arm_kinematics(config)
    q = start_posture(config, kin)
    _check_on_the_curve_start(config, kin, q)
    assert abs(measures.manipulability(kin.evaluate(q).J) - 0.023) <= START_ETA0_TOLERANCE
    # The nearest to initial_positions: nearer than postures with the same eta0 found
    # nearest random seeds.
    q_given = np.array(config.arm.initial_positions)
    reference = _curve_start(config)
    rng = np.random.default_rng(7)
    lower, upper = seed_box(kin)
    for _ in range(3):
        q_seed = rng.uniform(lower, upper)
        q_other, ok = solve_start_configuration(
            kin,
            reference.p_WC,
            reference.z_C,
            q_seed,
            max_tilt=start_tilt(config),
            eta0=0.023,
        )
        if ok:
            assert np.linalg.norm(q - q_given) <= np.linalg.norm(q_other - q_given) + 1e-9


def test_start_eta0_reaches_summary_json(tmp_path, redres_main):
    config = tmp_path / "eta.yaml"
    config.write_text("arm: {start_eta0: 0.023}\n")
    proc = redres_main(
        "trace", "--config", config, "--duration", "0.5", "--no-record", "--out", tmp_path / "o"
    )
    assert proc.returncode == 0, proc.stderr
    s = json.loads((tmp_path / "o" / "summary.json").read_text())
    assert abs(s["eta0"]["initial"] - 0.023) <= START_ETA0_TOLERANCE
    assert s["config"]["arm"]["start_eta0"] == 0.023
    # The solved posture is recorded: the summary's config reruns the same start.
    rerun = copy.deepcopy(Config())
    rerun.arm.initial_positions = s["config"]["arm"]["initial_positions"]
    rerun.arm.start_eta0 = 0.023
    kin = arm_kinematics(rerun)
    np.testing.assert_array_equal(start_posture(rerun, kin), rerun.arm.initial_positions)
