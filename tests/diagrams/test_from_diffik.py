"""docs/examples/from_diffik.py, the how-to "From Drake's DiffIK to redres": Drake's
``DifferentialInverseKinematicsIntegrator`` and our pose task on the same Panda (9
positions) and the same ``PiecewisePose``. On a line that leaves the reach, ours holds
eta0 >= b0 at every sample while Drake's falls below b0; on a reachable trajectory both
track, ours closer; eta0 at the logged positions is Drake's own Jacobian's; the pose
task's defaults hold the bound on the hardest targets tried, with and without
``polish_active``, where the paper's w0 does not.

The tolerance on eta0 >= b0: OSQP stops with the bound's row satisfied to its
``eps_abs`` [1/s] (the row: eta0's rate at least -k0 (eta0 - b0)), which lets eta0
settle up to eps_abs / k0 below b0 on its own; nothing tighter can be promised of a
command solved to that tolerance."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import load_example
from pydrake.multibody.tree import JacobianWrtVariable

from redres.experiments.from_diffik import stress_cases
from redres.systems.qp_controller import ControllerConfig
from redres.systems.tasks import PoseTask

pytest.importorskip("cmeel", reason="the 'robots' extra (example-robot-data)")
#: Closed-loop runs: out of the fast loop.
pytestmark = pytest.mark.slow

_C = ControllerConfig()
B0 = _C.b0
#: eta0's give the solver's tolerance allows (module docstring).
TOLERANCE = _C.solver.eps_abs / _C.k0


@pytest.fixture(scope="module")
def example():
    return load_example("from_diffik")


@pytest.fixture(scope="module")
def line(example):
    """The line past the reach, run with both controllers: (plant, trajectory, runs,
    evaluations)."""
    plant = example.add_panda()
    trajectory = example.line_past_reach(example.ready_pose(plant))
    duration = example.LINE_DURATION + example.HOLD
    runs = {
        "drake": example.simulate(
            example.drake_diffik_diagram(trajectory, example.READY), example.READY, duration
        ),
        "redres": example.simulate(
            example.redres_diagram(trajectory, example.READY), example.READY, duration
        ),
    }
    evaluations = {k: example.evaluate(plant, trajectory, r) for k, r in runs.items()}
    return plant, trajectory, runs, evaluations


def test_on_a_line_past_the_reach_ours_holds_eta0_above_b0_and_drakes_falls_below(line):
    """The issue's done-when: at every logged sample, ours' eta0 >= b0 (within the
    solver's tolerance), from the controller's own ``measures`` and from the logged q
    alike; Drake's DiffIK on the same line falls below b0, toward 0 (the arm stretched
    out), and stays there while the target is out of reach."""
    _, _, runs, evaluations = line
    ours, drake = evaluations["redres"], evaluations["drake"]
    measures = runs["redres"].measures.eta0
    assert ours.eta0.size == measures.size == runs["redres"].q.shape[1] > 1000
    np.testing.assert_allclose(measures, ours.eta0, rtol=1e-9)  # one definition
    assert ours.eta0.min() >= B0 - TOLERANCE
    assert runs["redres"].fallbacks == 0
    assert drake.eta0.min() < 0.2 * B0
    assert np.mean(drake.eta0 < B0) > 0.3  # not one sample: a stretch of the run
    # Ours, still a tool for the task: the target is followed as far as eta0 allows.
    assert ours.position_error[-1] < drake.position_error[-1] + 0.05  # [m]


def test_eta0_at_the_logged_positions_is_that_of_drakes_own_jacobian(line):
    """The eta0 both controllers are judged by, against Drake's
    CalcJacobianSpatialVelocity of the tool frame at the same positions (the 7 arm
    columns; the fingers move no frame of the hand): sqrt(det(J J^T)) alike."""
    plant, _, runs, evaluations = line
    context = plant.CreateDefaultContext()
    frame, W = plant.GetFrameByName("panda_hand_tcp"), plant.world_frame()
    for name, run in runs.items():
        for k in np.linspace(0, run.q.shape[1] - 1, 25).astype(int):
            plant.SetPositions(context, run.q[:, k])
            J = plant.CalcJacobianSpatialVelocity(
                context, JacobianWrtVariable.kV, frame, [0, 0, 0], W, W
            )
            np.testing.assert_array_equal(J[:, 7:], 0.0)
            J = J[:, :7]
            # sqrt(det(J J^T)), as the product of J's singular values: the determinant
            # of J J^T loses the digits of an eta0 near 0 (Drake's arm stretched out).
            eta0 = np.prod(np.linalg.svd(J, compute_uv=False))
            assert eta0 == pytest.approx(np.sqrt(max(np.linalg.det(J @ J.T), 0.0)), abs=1e-8)
            assert evaluations[name].eta0[k] == pytest.approx(eta0, rel=1e-8, abs=1e-12)


def test_the_line_leaves_the_reach_where_drakes_diffik_stops_following(example, line):
    """Where InverseKinematics says the target leaves the reach, Drake's DiffIK (which
    follows it to the edge) stops following: within a millimetre or two before, more
    than a centimetre off half a second after."""
    plant, trajectory, runs, evaluations = line
    leave = example.leaves_reach(plant, trajectory, list(runs.values()))
    assert 1.0 < leave < example.LINE_DURATION
    drake = evaluations["drake"]
    assert drake.position_error[drake.times < leave - 0.1].max() < 2e-3  # [m]
    assert drake.position_error[drake.times > leave + 0.5].min() > 1e-2


def test_on_the_reachable_trajectory_both_track_and_ours_closer(example):
    """The pick-and-place: neither controller near b0; both within a millimetre rms;
    ours, which feeds the desired velocity forward, closer than Drake's, which closes
    each tick's pose error in the next."""
    r = example.compare("reachable")
    for name in ("drake", "redres"):
        assert r[name]["eta0_min"] > B0 and r[name]["position_rms_mm"] < 1.0
        assert r[name]["orientation_rms_deg"] < 0.5
    assert r["redres"]["position_rms_mm"] < r["drake"]["position_rms_mm"]
    assert r["redres"]["fallbacks"] == 0 and r["leaves_reach_s"] is None


#: The cases of the pose task's defaults that came nearest b0 at the paper's w0, and one
#: of each kind that is not a line (experiments/from_diffik.py's stress_cases).
HARDEST = (
    "line up 1 m/s",
    "line up 0.2 m/s",
    "line down 0.05 m/s",
    "line forward 0.05 m/s",
    "line diagonal 0.2 m/s",
    "far outside the workspace",
    "a step 0.6 m forward",
    "an orientation out of the wrist's reach",
)


def _lowest_eta0(example, case, task: PoseTask, polish: bool) -> tuple[float, int]:
    controller = ControllerConfig()
    controller.solver.polish_active = polish
    built = example.redres_diagram(case.trajectory, example.READY, task, controller)
    run = example.simulate(built, example.READY, case.duration)
    return float(np.min(run.measures.eta0)), run.fallbacks


@pytest.mark.parametrize("polish", [False, True], ids=["osqp", "polish_active"])
def test_the_pose_tasks_defaults_hold_the_bound_whatever_the_target_does(example, polish):
    """Lines past the reach up to 1 m/s, a target 2.7 m away, a step past the reach, an
    orientation the wrist cannot reach: eta0 >= b0 within the solver's tolerance at
    every tick, no fallback."""
    cases = {c.name: c for c in stress_cases(example)}
    for name in HARDEST:
        eta0, fallbacks = _lowest_eta0(example, cases[name], PoseTask(), polish)
        assert eta0 >= B0 - TOLERANCE, name
        assert fallbacks == 0, name


def test_at_the_papers_w0_the_bound_gives_more_than_a_pose_task_allows(example):
    """Why the pose task has its own weight: with the paper's w0 (the task's weight
    None), the slow line down sinks eta0 more than 1e-3 below b0."""
    case = {c.name: c for c in stress_cases(example)}["line down 0.05 m/s"]
    task = PoseTask(PoseTask.Config(singular_region_slack_weight=None))
    eta0, _ = _lowest_eta0(example, case, task, polish=False)
    assert eta0 < B0 - 1e-3
