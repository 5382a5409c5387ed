"""One lock around the tests' `make` runs. Under pytest-xdist (`make test` runs `pytest -n 2`)
every worker has its own session fixtures, so two workers may ask for the same build (the
simulator's firmware in build/hil/fw, the fuzzer, the simavr harness) at the same moment; two
makes of one target in one tree write the same files. The lock is a file lock, so it also holds
between a test run and a `make` started by hand with the same lock (flock build/.tests-make.lock).
Not re-entrant: never nest two `locked_run`s in one process."""
import fcntl
import subprocess
from contextlib import contextmanager
from pathlib import Path

LOCK = Path(__file__).resolve().parents[1] / "build" / ".tests-make.lock"


@contextmanager
def make_lock():
    LOCK.parent.mkdir(parents=True, exist_ok=True)
    with open(LOCK, "a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def locked_run(cmd, **kw) -> subprocess.CompletedProcess:
    """subprocess.run(cmd, **kw) holding the lock (for `make` commands)."""
    with make_lock():
        return subprocess.run(cmd, **kw)
