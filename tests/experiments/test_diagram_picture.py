"""``redres diagram``: Drake's Graphviz text of the tracing diagram names every port and
draws every connection; ``dot`` renders it when installed; without ``dot`` the command
says how to install it and still writes the .dot file; the committed
``docs/diagram.svg`` shows the current diagram."""

import os
import re
import shutil

import pytest
from helpers import ROOT, redres

from redres.diagrams.config import Config
from redres.diagrams.scenario import resolve_scenario
from redres.diagrams.tracing import MakeTracingDiagram
from redres.experiments.diagram_picture import GraphvizError, graphviz_text, render

#: Closed-loop runs, CLI subprocesses, browsers or servers: out of the fast loop.
pytestmark = pytest.mark.slow


@pytest.fixture
def dot() -> str:
    """Graphviz's dot; the test is skipped without it, except in CI."""
    path = shutil.which("dot")
    if path is None:
        if os.environ.get("REDRES_REQUIRE_GRAPHVIZ") == "1":
            pytest.fail("REDRES_REQUIRE_GRAPHVIZ=1 but Graphviz's dot is not on PATH")
        pytest.skip("Graphviz's dot is not installed")
    return path


def _config(mode: str) -> Config:
    config = Config()
    config.simulation.mode = mode
    return config


def _nodes(dot_text: str) -> dict[str, str]:
    """Subsystem name -> its Graphviz node id (``s<N>``; a diagram drawn inside is the
    cluster ``cluster<N>diagram``, its ports the nodes ``s<N>in`` and ``s<N>out``)."""
    leaves = re.findall(r"^(s\d+) \[.*?name=(\w+)", dot_text, re.M | re.S)
    diagrams = re.findall(r"^subgraph cluster(\d+)diagram \{.*?name=(\w+)", dot_text, re.M | re.S)
    return {name: node for node, name in leaves} | {name: f"s{n}" for n, name in diagrams}


def _edges(dot_text: str) -> set[tuple[str, str, str, str]]:
    """(source node, output port, destination node, input port) of every connection
    between two subsystems, through the exported ports of the diagrams between them
    (Drake draws an exported port as a node ``s<N>in`` or ``s<N>out`` of its own)."""
    forward: dict[tuple[str, str], list[tuple[str, str]]] = {}
    for a, y, b, u in re.findall(r"^(s\w+):(\w+):e -> (s\w+):(\w+):w", dot_text, re.M):
        forward.setdefault((a, y), []).append((b, u))
    edges = set()
    for (a, y), targets in forward.items():
        if a.endswith(("in", "out")):
            continue
        todo = list(targets)
        while todo:
            b, u = todo.pop()
            if b.endswith(("in", "out")):
                todo.extend(forward.get((b, u), []))
            else:
                edges.add((a, y, b, u))
    return edges


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_the_graphviz_text_names_every_subsystem_and_port(mode):
    config = _config(mode)
    text = graphviz_text(resolve_scenario(config))
    diagram = MakeTracingDiagram(resolve_scenario(config))
    nodes = _nodes(text)
    for system in diagram.GetSystems():
        assert system.get_name() in nodes, system.get_name()
        ports = [system.get_input_port(i) for i in range(system.num_input_ports())]
        ports += [system.get_output_port(i) for i in range(system.num_output_ports())]
        for port in ports:
            assert f">{port.get_name()}<" in text, (system.get_name(), port.get_name())


@pytest.mark.parametrize("mode", ["kinematic", "dynamic"])
def test_the_graphviz_text_draws_reference_evaluator_controller_arm(mode):
    text = graphviz_text(resolve_scenario(_config(mode)))
    nodes, edges = _nodes(text), _edges(text)

    def connected(source: str, y: int, destination: str, u: int) -> bool:
        return (nodes[source], f"y{y}", nodes[destination], f"u{u}") in edges

    # reference -> evaluator (its input 1, "reference"); evaluator's task_state ->
    # controller; controller's commanded_velocity -> the arm's command fan-out.
    assert connected("lissajous_reference", 0, "measure_evaluator", 1)
    assert connected("measure_evaluator", 0, "task_qp_controller", 0)
    assert connected("task_qp_controller", 0, "command", 0)
    arm = "kinematic_arm" if mode == "kinematic" else "desired_position"
    assert connected("command", 0, arm, 0)
    # and the arm's position back to the evaluator (input 0, "position")
    position = "kinematic_arm" if mode == "kinematic" else "state_split"
    assert connected(position, 0, "measure_evaluator", 0)


def test_diagram_command_writes_the_dot_text_and_the_pictures(tmp_path, dot):
    out = tmp_path / "diagram"
    proc = redres("diagram", "--mode", "dynamic", "--out", out)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(out / f"diagram.{x}") for x in ("dot", "svg", "png")]
    text = (out / "diagram.dot").read_text()
    assert text.startswith("digraph") and "name=joint_controller" in text
    svg = (out / "diagram.svg").read_text()
    assert "<svg" in svg and "task_qp_controller" in svg and "joint_controller" in svg
    assert (out / "diagram.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not list(out.glob(".*.redres-tmp-*"))


def test_without_dot_the_command_says_how_to_install_it(tmp_path):
    empty = tmp_path / "bin"
    empty.mkdir()
    out = tmp_path / "diagram"
    proc = redres("diagram", "--out", out, env={"PATH": str(empty)})
    assert proc.returncode == 0, proc.stderr
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == ["diagram.dot"]
    hint = [line for line in proc.stderr.splitlines() if "apt-get install graphviz" in line]
    assert len(hint) == 1 and str(out / "diagram.dot") in hint[0]
    assert hint[0].endswith(f"-o {out / 'diagram.svg'}")  # beside the .dot, not in the cwd


def test_a_bad_config_writes_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("controller: {b2: 1.2}\n")
    out = tmp_path / "diagram"
    proc = redres("diagram", "--config", bad, "--out", out)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("redres diagram: error: ")
    assert not out.exists()


def test_a_failing_dot_is_a_one_line_error(dot):
    with pytest.raises(GraphvizError, match=r"dot -Tsvg failed \(exit status 1\): .*syntax"):
        render("digraph { this is not dot", "svg", dot)


def test_the_committed_picture_shows_the_current_diagram():
    """docs/diagram.svg names every subsystem and port of today's default diagram; when
    this fails, regenerate it: ``redres diagram --out DIR``, then copy DIR/diagram.svg."""
    svg = (ROOT / "docs" / "diagram.svg").read_text()
    diagram = MakeTracingDiagram(resolve_scenario(Config()))
    for system in diagram.GetSystems():
        assert f"name={system.get_name()}<" in svg, system.get_name()
        for i in range(system.num_input_ports()):
            assert f">{system.get_input_port(i).get_name()}<" in svg
        for i in range(system.num_output_ports()):
            assert f">{system.get_output_port(i).get_name()}<" in svg
