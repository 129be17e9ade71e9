"""The ``redres`` command's entry point (``pyproject.toml``'s ``[project.scripts]``).

The commands themselves are the application, ``redres.experiments.cli``; no module of
the library imports this one.
"""

import sys


def main(argv: list[str] | None = None) -> int:
    """Runs ``redres`` with ``argv`` (default: the command line); returns the exit code."""
    from redres.experiments.cli import main as run

    return run(argv)


if __name__ == "__main__":
    sys.exit(main())
