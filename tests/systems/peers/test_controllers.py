"""The peers' ``Add...`` functions (systems/peers/controllers.py): each builds its
controller inside the same subsystem as ``AddTaskController``, with the same ports;
``AddPeerController`` picks the one a run's method names; the section is copied; a
method that is not a peer's, or a peer without its model, is named."""

import pytest
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from redres.diagrams import AddTaskController
from redres.diagrams.arm import AddArmModel, arm_description
from redres.systems.peers import (
    PEER_METHODS,
    AddDiffIkController,
    AddPeerController,
    PeerModel,
    RunControllerConfig,
)


def _plant(config):
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlantSceneGraph(builder, 0.0)
    AddArmModel(plant, config.arm)
    plant.Finalize()
    return builder, plant


def _ports(system) -> tuple[list[str], list[str]]:
    inputs = [system.get_input_port(i).get_name() for i in range(system.num_input_ports())]
    outputs = [system.get_output_port(i).get_name() for i in range(system.num_output_ports())]
    return inputs, outputs


@pytest.mark.parametrize("method", PEER_METHODS)
def test_each_peer_has_the_ports_of_our_controller(pr2, method):
    if method == "pink":
        pytest.importorskip("pinocchio", reason="the 'peers' extra")
    config, kin, q0 = pr2
    frame = config.arm.end_effector_frame
    builder, plant = _plant(config)
    ours = AddTaskController(builder, plant, tool_frame=frame, X_FT=config.X_ET)
    builder, plant = _plant(config)
    section = RunControllerConfig(method=method)
    peer = PeerModel(description=arm_description(config), q_nominal=q0)
    theirs = AddPeerController(
        builder, plant, tool_frame=frame, X_FT=config.X_ET, controller=section, peer=peer
    )
    assert _ports(theirs) == _ports(ours)
    assert theirs.controller.get_name() == f"{method}_controller"
    assert theirs.measure_evaluator.get_name() == "measure_evaluator"
    assert theirs.method == method


def test_the_section_is_copied(pr2):
    """A section edited after building changes nothing built from it."""
    config, kin, q0 = pr2
    builder, plant = _plant(config)
    section = RunControllerConfig(method="diffik")
    built = AddDiffIkController(
        builder, plant, tool_frame=config.arm.end_effector_frame, controller=section
    )
    k1 = section.k1
    section.k1 = 123.0
    assert built.controller._tick._k1 == k1


def test_a_method_that_is_not_a_peers_or_a_peer_without_its_model_is_named(pr2):
    config, kin, q0 = pr2
    builder, plant = _plant(config)
    frame = config.arm.end_effector_frame
    with pytest.raises(ValueError, match=r"controller.method = 2: a peer is one of diffik"):
        AddPeerController(builder, plant, tool_frame=frame, controller=RunControllerConfig())
    with pytest.raises(ValueError, match="pass peer=PeerModel"):
        AddPeerController(
            builder, plant, tool_frame=frame, controller=RunControllerConfig(method="pink")
        )
    with pytest.raises(ValueError, match="methods 0, 1, 2"):
        AddTaskController(
            builder, plant, tool_frame=frame, controller=RunControllerConfig(method="diffik")
        )
