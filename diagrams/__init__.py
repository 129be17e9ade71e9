"""Drake diagrams wiring the systems with a MultibodyPlant arm, and the ``redres`` CLI.

The builders a user's own diagram takes, from this package::

    from redres.diagrams import AddLissajousReference, AddTaskController

(``diagrams.task_controller``; loaded when first asked for, so that ``redres.diagrams.cli``
starts without them).
"""

from __future__ import annotations

import importlib

#: The public names of this package and the module each lives in.
_PUBLIC = {
    "AddActiveDofScatter": "redres.diagrams.task_controller",
    "AddTaskController": "redres.diagrams.task_controller",
    "AddLissajousReference": "redres.diagrams.task_controller",
    "AddPathReference": "redres.diagrams.task_controller",
    "TaskController": "redres.diagrams.task_controller",
    "BuildTracingDiagram": "redres.diagrams.builders",
    "TracingDiagram": "redres.diagrams.builders",
    "Scenario": "redres.diagrams.scenario",
    "load_scenario": "redres.diagrams.scenario",
    "resolve_scenario": "redres.diagrams.scenario",
    "simulate": "redres.diagrams.run",
}

__all__ = sorted(_PUBLIC)


def __getattr__(name: str):
    if name in _PUBLIC:
        return getattr(importlib.import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'redres.diagrams' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_PUBLIC))
