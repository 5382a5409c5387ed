"""The firmware builds the benches run: `make firmware LAW=... BUILD=build/hil/fw-LAW` (or, with
--no-build, what is there), the simulator's test firmware, and the CPU time of child processes
(the bridge)."""

from __future__ import annotations

import re
import resource
import subprocess
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TEST_FW = REPO / "tests" / "hil" / "fw" / "hil_testfw.c"
BUILD_ROOT = Path("build") / "hil"       # BUILD_ROOT/fw-LAW (relative to the repository)
NO_BUILD = False


def configure(root: Path, no_build: bool) -> None:
    """Where the builds go, and whether to build at all (the command line's --fw-root, --no-build)."""
    global BUILD_ROOT, NO_BUILD
    BUILD_ROOT, NO_BUILD = Path(root), bool(no_build)


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def build_firmware(law: str) -> tuple[Path, dict]:
    build = BUILD_ROOT / f"fw-{law}"
    if NO_BUILD:
        elf = (REPO / build / "firmware" / "scout.elf")
        info = {"law": law, "built": elf.exists(), "elf": str(elf)}
        if not elf.exists():
            info["error"] = "no ELF (--no-build)"
        return elf, info
    proc = subprocess.run(["make", "-s", "firmware", f"LAW={law}", f"BUILD={build}"], cwd=REPO,
                          capture_output=True, text=True)
    info = {"law": law, "built": proc.returncode == 0}
    m = re.search(r"flash (\d+) B .* static RAM (\d+) B", proc.stdout)
    if m:
        info["flash_bytes"], info["ram_bytes"] = int(m.group(1)), int(m.group(2))
    info["elf"] = str(build / "firmware" / "scout.elf")
    if proc.returncode:
        info["error"] = (proc.stderr.strip().splitlines() or ["?"])[-1]
    return REPO / build / "firmware" / "scout.elf", info


def test_firmware() -> Path:
    out = REPO / "build" / "hil" / "bench" / "hil_testfw.elf"
    out.parent.mkdir(parents=True, exist_ok=True)
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-DF_CPU=16000000UL", "-Os", "-o", str(out),
                    str(TEST_FW)], check=True)
    return out
