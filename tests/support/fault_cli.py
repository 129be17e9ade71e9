"""``redres`` with a fault armed (``faults.arm_from_environment``): what the subprocess
tests of tests/experiments/test_faults.py run (``python -P fault_cli.py ARGS``, with
tests/support on PYTHONPATH)."""

import sys

import faults

faults.arm_from_environment()

from redres.experiments.cli import main  # noqa: E402

sys.exit(main())
