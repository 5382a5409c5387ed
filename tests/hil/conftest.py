"""Fixtures of the simulator tests: the bridge built by its make rule, the test firmware built by avr-gcc."""

import shutil
import subprocess
from pathlib import Path

import pytest

from buildlock import locked_run

REPO = Path(__file__).resolve().parents[2]
FW_SRC = Path(__file__).resolve().parent / "fw" / "hil_testfw.c"


@pytest.fixture(scope="session")
def bridge_exe() -> Path:
    """build/hil/scout-bridge, made by hil_sim/hil.mk (standalone, so firmware.mk cannot break it)."""
    if not shutil.which("pkg-config") or subprocess.run(
            ["pkg-config", "--exists", "simavr"]).returncode != 0:
        pytest.fail("libsimavr-dev missing: run `make deps` (as root)")
    locked_run(["make", "-s", "-f", "hil_sim/hil.mk", "hil-bridge", "BUILD=build"], cwd=REPO, check=True)
    exe = REPO / "build" / "hil" / "scout-bridge"
    assert exe.exists()
    return exe


@pytest.fixture(scope="session")
def test_fw(tmp_path_factory) -> Path:
    """tests/hil/fw/hil_testfw.c compiled for the ATmega2560 into a temporary directory."""
    if not shutil.which("avr-gcc"):
        pytest.fail("avr-gcc missing: run `make deps` (as root)")
    out = tmp_path_factory.mktemp("hilfw") / "hil_testfw.elf"
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-DF_CPU=16000000UL", "-Os", "-Wall",
                    "-Wextra", "-Werror", "-o", str(out), str(FW_SRC)], check=True)
    return out


@pytest.fixture(scope="session")
def scout_elf() -> Path:
    """The real firmware (firmware/, law psa1), built by its own make rule into build/hil/fw
    (a directory of its own, so a concurrent `make firmware` cannot race this one)."""
    if not shutil.which("avr-gcc"):
        pytest.fail("avr-gcc missing: run `make deps` (as root)")
    proc = locked_run(["make", "-s", "firmware", "LAW=psa1", "BUILD=build/hil/fw"], cwd=REPO,
                      capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail("make firmware failed:\n" + proc.stdout[-3000:] + proc.stderr[-3000:])
    elf = REPO / "build" / "hil" / "fw" / "firmware" / "scout.elf"
    assert elf.exists()
    return elf


@pytest.fixture(scope="session")
def elf_200hz() -> Path:
    """The product firmware: the default law (psa1g40q, fixed point) and the default 200 Hz
    control period, built into build/hil/fw-200hz."""
    proc = locked_run(["make", "-s", "firmware", "LAW=psa1g40q", "BUILD=build/hil/fw-200hz"],
                      cwd=REPO, capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.fail("make firmware failed:\n" + proc.stdout[-3000:] + proc.stderr[-3000:])
    return REPO / "build" / "hil" / "fw-200hz" / "firmware" / "scout.elf"
