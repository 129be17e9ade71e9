"""The application's errors, each a one-line message and exit status 2 (``GraphvizError``:
1), in one light module so that the command line catches them without importing the
modules that raise them."""

__all__ = ["EngineError", "GraphvizError", "MeshcatError", "OutputError", "UsageError"]


class UsageError(ValueError):
    """Bad input that is not a configuration field (e.g. an output directory)."""


class OutputError(ValueError):
    """An output path that cannot be used; the message names the path and the reason."""


class EngineError(ValueError):
    """The engine cannot start (e.g. an unreachable scheduler); the message says why."""


class MeshcatError(ValueError):
    """A --host or --port Meshcat cannot listen on (the message names it and why)."""


class GraphvizError(RuntimeError):
    """Graphviz's ``dot`` failed on the diagram's text (the message says how)."""
