"""Drake diagrams wiring the systems with a MultibodyPlant arm.

The builders a user's own diagram takes, from this package::

    from redres.diagrams import AddLissajousReference, AddTaskController

and the tracing diagram, its scenario and its run (``diagrams.builders``,
``diagrams.scenario``, ``diagrams.run``).
"""

from redres.diagrams.builders import BuildTracingDiagram, TracingDiagram
from redres.diagrams.run import simulate
from redres.diagrams.scenario import Scenario, load_scenario, resolve_scenario
from redres.diagrams.task_controller import (
    AddActiveDofScatter,
    AddLissajousReference,
    AddPathReference,
    AddTaskController,
    TaskController,
)

__all__ = [
    "AddActiveDofScatter",
    "AddLissajousReference",
    "AddPathReference",
    "AddTaskController",
    "BuildTracingDiagram",
    "Scenario",
    "TaskController",
    "TracingDiagram",
    "load_scenario",
    "resolve_scenario",
    "simulate",
]
