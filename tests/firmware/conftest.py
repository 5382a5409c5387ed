"""Fixtures for the firmware tests: the AVR build, the host-compiled logic, the dialect, simavr."""
import shutil
import subprocess

import pytest

from fwtest import BUILD, HostFirmware, build_core, dialect_module, load_core, run_make


@pytest.fixture(scope="session")
def firmware_build():
    """`make firmware`: ELF, hex and every generated header; returns make's output."""
    if shutil.which("avr-gcc") is None:
        pytest.skip("avr-gcc not installed")
    return run_make("firmware")


@pytest.fixture(scope="session")
def mav(firmware_build):
    return dialect_module()


@pytest.fixture(scope="session")
def core(firmware_build):
    """firmware/src/core + the generated law + tests/firmware/host_hal.c as a host shared library."""
    return load_core(build_core())


@pytest.fixture
def fw(core, mav):
    f = HostFirmware(core, mav)
    f.boot()
    return f


@pytest.fixture(scope="session")
def harness(firmware_build):
    if shutil.which("pkg-config") is None or subprocess.run(
            ["pkg-config", "--exists", "simavr"]).returncode != 0:
        pytest.skip("libsimavr-dev not installed")
    run_make("firmware-sim-harness")
    return BUILD / "firmware" / "sim_harness"
