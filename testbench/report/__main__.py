"""`python -m testbench.report DIR`: (re)write DIR/index.html from a results folder of `testbench run`."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from testbench.errors import InputError
from testbench.report.suite import write_report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m testbench.report", description=__doc__.split(":", 1)[1].strip())
    parser.add_argument("results_dir", type=Path)
    args = parser.parse_args(argv)
    try:
        print(write_report(args.results_dir))
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
