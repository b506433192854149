"""The ``sim-autopilot`` command line (a stub until issue 3)."""

from __future__ import annotations

import sys

EXIT_USAGE = 2


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``sim-autopilot``; not implemented yet."""
    del argv  # parsed once the simulated autopilots exist
    print("sim-autopilot: not implemented yet (see issue 3)", file=sys.stderr)
    return EXIT_USAGE


if __name__ == "__main__":
    sys.exit(main())
