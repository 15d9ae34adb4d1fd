"""The ``swarmplan`` command's entry point (also ``python -m swarmplan``).

It imports the command line inside a guard, so Ctrl-C while the program is still
starting (loading NumPy, the kernels) ends with one line, not a traceback.
"""

from __future__ import annotations

import sys


def main() -> None:
    try:
        from .cli import main as run
    except KeyboardInterrupt:
        print("interrupted while starting: nothing written", file=sys.stderr)
        sys.exit(130)
    run()


if __name__ == "__main__":
    main()
