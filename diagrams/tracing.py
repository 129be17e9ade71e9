"""The reactive tracing diagram, in one import: a PR2 (or any 7-DOF arm) traces a
Lissajous curve on a plate.

The pieces live in their own modules -- ``diagrams.scenario`` (a configuration resolved
once), ``diagrams.builders`` (the ``Add...`` builders and ``MakeTracingDiagram``),
``diagrams.drawing`` (Meshcat), ``diagrams.run`` (``simulate``) and
``diagrams.interrupt`` (Ctrl-C) -- and this module gathers what a user reaches for::

    from redres.diagrams.tracing import MakeTracingDiagram, simulate
"""

from redres.diagrams.builders import (
    LOG_NAMES,
    AddArm,
    AddLissajousReference,
    AddLoggers,
    AddPathReference,
    AddPlate,
    AddTaskController,
    ArmPorts,
    BuildTracingDiagram,
    MakeTracingDiagram,
    TracingDiagram,
    column_names,
)
from redres.diagrams.drawing import (
    AddVisualization,
    DrawToolPath,
    FinishRecording,
)
from redres.diagrams.run import TracingRun, simulate
from redres.diagrams.scenario import Scenario, load_scenario, resolve_scenario
from redres.diagrams.task_controller import TaskController

__all__ = [
    "LOG_NAMES",
    "AddArm",
    "AddLissajousReference",
    "AddLoggers",
    "AddPathReference",
    "AddPlate",
    "AddTaskController",
    "AddVisualization",
    "ArmPorts",
    "BuildTracingDiagram",
    "DrawToolPath",
    "FinishRecording",
    "MakeTracingDiagram",
    "Scenario",
    "TaskController",
    "TracingDiagram",
    "TracingRun",
    "column_names",
    "load_scenario",
    "resolve_scenario",
    "simulate",
]
