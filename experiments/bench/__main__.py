"""``python -m redres.experiments.bench [--docs DIR] [--write]``: docs/benchmarks.md and
real_arm.md's sentence from the JSON committed in ``--docs``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from redres.experiments.bench.tables import benchmarks_page, bus_sentence_page
from redres.experiments.outputs import atomic_write_text


def main(argv: list[str] | None = None) -> int:
    """``python -m redres.experiments.bench [--docs DIR] [--write]``: prints (or writes)
    the benchmarks page and real_arm.md's sentence from the JSON in ``--docs``."""
    parser = argparse.ArgumentParser(prog="python -m redres.experiments.bench")
    parser.add_argument("--docs", type=Path, default=Path("docs"), help="the JSON's folder")
    parser.add_argument(
        "--write",
        action="store_true",
        help="write DOCS/benchmarks.md and the sentence in DOCS/howto/real_arm.md",
    )
    args = parser.parse_args(argv)
    try:
        page = benchmarks_page(args.docs)
        real_arm = bus_sentence_page(args.docs)
    except (OSError, KeyError, ValueError, json.JSONDecodeError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.write:
        atomic_write_text(args.docs / "benchmarks.md", page)
        atomic_write_text(args.docs / "howto" / "real_arm.md", real_arm)
    else:
        print(page)
    return 0


if __name__ == "__main__":
    sys.exit(main())
