"""`python -m scout_host.link.logdump [mavlogdump options] FILE.tlog`: pymavlink's mavlogdump with
the Scout dialect registered, so SCOUT_* messages are decoded by name (plain `mavlogdump.py
FILE.tlog` reads the same file and shows them as UNKNOWN_540xx)."""
from __future__ import annotations

import runpy
import sys

from . import dialect


def main(argv=None) -> int:
    dialect.load()
    rest = sys.argv[1:] if argv is None else argv
    sys.argv = ["mavlogdump.py", "--dialect", dialect.NAME] + list(rest)
    runpy.run_module("pymavlink.tools.mavlogdump", run_name="__main__")
    return 0


if __name__ == "__main__":
    sys.exit(main())
