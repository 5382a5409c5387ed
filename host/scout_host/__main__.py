"""`python -m scout_host ...` is `scout-host ...`."""
import sys

from scout_host.cli import main

sys.exit(main())
