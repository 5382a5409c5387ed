"""Fixtures of the host tests: the robot model, the CLI run as a subprocess (so that signals,
exit codes and output are what a user gets), and the simulator's build products."""
import subprocess
import sys
from pathlib import Path

import pytest

from buildlock import locked_run

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(Path(__file__).resolve().parent))  # hosttest.py: the CLI runners


BUILT = ("build/firmware/scout.elf", "build/hil/scout-bridge",
         "build/gen/mavlink/python/scout_mavlink.py")


@pytest.fixture(scope="session")
def sim_built():
    """The firmware ELF, the simulator bridge and the dialect module; made by their make rules
    when missing (`make test` is expected to have built them: make knows when they are stale)."""
    if not all((REPO / p).exists() for p in BUILT):
        r = locked_run(["make", "-s", "firmware", "hil-bridge"], cwd=REPO, capture_output=True,
                       text=True)
        if r.returncode != 0:
            pytest.fail("make firmware hil-bridge failed:\n" + r.stdout[-2000:] + r.stderr[-2000:])
    for p in BUILT:
        assert (REPO / p).exists(), p
    return REPO / "build" / "firmware" / "scout.elf"


@pytest.fixture(scope="session")
def dialect_built():
    """The generated dialect module (the link and the scripted firmware of fakefw.py use it)."""
    if not (REPO / BUILT[2]).exists():
        r = locked_run(["make", "-s", "firmware-gen"], cwd=REPO, capture_output=True, text=True)
        if r.returncode != 0:
            pytest.fail("make firmware-gen failed:\n" + r.stdout[-2000:] + r.stderr[-2000:])
    return REPO / BUILT[2]
