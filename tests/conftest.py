"""Session fixtures of every suite: each robot is loaded (model derived or read from
build/cache, then lambdified) once per test session. arm7 costs about ten seconds to derive and print, so
only the few tests that ask for it pay for it. refmodel.py (tests/model), the independent
second derivation of the dynamics, is importable from every suite, and linkfaults.py (one fault in a frame)."""
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "model"))      # refmodel.py
sys.path.insert(0, str(Path(__file__).resolve().parent))                # linkfaults.py


@pytest.fixture(scope="session")
def scout3():
    from scout_model import load_robot
    return load_robot("scout3")


@pytest.fixture(scope="session")
def scout3_flex():
    from scout_model import load_robot
    return load_robot("scout3_flex")


@pytest.fixture(scope="session")
def planar3():
    from scout_model import load_robot
    return load_robot("planar3")


@pytest.fixture(scope="session")
def arm7():
    from scout_model import load_robot
    return load_robot("arm7")


@pytest.fixture(scope="session")
def robots(request):
    """Lazy access by name, so parametrised tests load only what they use."""
    return lambda name: request.getfixturevalue(name)

