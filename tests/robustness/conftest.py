"""Fixtures of the robustness tests: the firmware build and its host-compiled logic (the helpers of
tests/firmware, reused), the generated dialect module."""
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "firmware"))

from fwtest import HOST_DIR, HostFirmware, build_core, dialect_module, load_core, run_make  # noqa: E402


@pytest.fixture(scope="session")
def firmware_build():
    if shutil.which("avr-gcc") is None:
        pytest.fail("avr-gcc missing: run `make deps` (as root)")
    return run_make("firmware")


@pytest.fixture(scope="session")
def mav(firmware_build):
    return dialect_module()


@pytest.fixture(scope="session")
def core(firmware_build):
    # a file of its own: tests/firmware may have the default one loaded in this session
    lib = load_core(build_core(HOST_DIR / "libscout_core_robustness.so"))
    import ctypes
    lib.sha256_init.argtypes = [ctypes.c_void_p]
    lib.sha256_update.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint16]
    lib.sha256_final.argtypes = [ctypes.c_void_p, ctypes.c_char_p, ctypes.c_uint8]
    for f in (lib.sha256_init, lib.sha256_update, lib.sha256_final):
        f.restype = None
    return lib


@pytest.fixture
def fw(core, mav):
    f = HostFirmware(core, mav)
    f.boot()
    return f


@pytest.fixture(scope="session")
def sim_ready(firmware_build):
    """The firmware ELF and the simulator bridge (scout_hil.start uses both)."""
    run_make("hil-bridge")
    return True


@pytest.fixture
def sim_pty(sim_ready):
    """The simulated robot on a pty, paced to real time (for the wall-clock host)."""
    import scout_hil
    from scout_bench.experiment import robot_of, start_pose
    run = scout_hil.start(uart="pty", pace=1.0, q0=start_pose(robot_of()))
    yield run
    run.stop()
