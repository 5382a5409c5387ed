"""The build: sizes within budget, generated MAVLink code reproducible, flash port checks, and the
source conventions (one-line header comment per file, a reason on every #include)."""
import filecmp
import re

from buildlock import locked_run
from fwtest import BUILD, ROOT

FW_SRC = ROOT / "firmware" / "src"


def test_firmware_sizes_printed_and_within_budget(firmware_build):
    m = re.search(r"flash (\d+) B .* static RAM (\d+) B", firmware_build)
    assert m, firmware_build
    flash, ram = int(m.group(1)), int(m.group(2))
    assert ram <= 4096 and flash < 256 * 1024
    assert (BUILD / "firmware" / "scout.hex").read_text().startswith(":")


def test_mavlink_generation_is_byte_identical(firmware_build, tmp_path):
    dirs = []
    for name in ("a", "b"):
        d = tmp_path / name
        proc = locked_run(["make", "-s", "-C", str(ROOT), f"MAVGEN_DIR={d}", f"{d}/.stamp"],
                          capture_output=True, text=True)
        assert proc.returncode == 0, proc.stderr
        dirs.append(d)
    files = sorted(p.relative_to(dirs[0]) for p in dirs[0].rglob("*")
                   if p.is_file() and p.suffix != ".log")  # logs name the directory
    assert any(f.name == "scout_mavlink.py" for f in files)
    assert any(f.name == "mavlink_msg_scout_telemetry.h" for f in files)
    _, mismatch, errors = filecmp.cmpfiles(dirs[0], dirs[1], [str(f) for f in files], shallow=False)
    assert not mismatch and not errors
    assert '"pinned"' in (dirs[0] / "scout" / "version.h").read_text()


def test_flash_checks_the_port(firmware_build):
    for args, text in ((["flash"], "no serial port given"),
                       (["flash", "PORT=/dev/ttyNOPE0"], "does not exist"),
                       (["flash", f"PORT={ROOT / 'Makefile'}"], "not a serial")):
        proc = locked_run(["make", "-s", "-C", str(ROOT), *args], capture_output=True,
                          text=True, timeout=60)
        assert proc.returncode != 0 and text in proc.stderr, (args, proc.stderr)


def test_source_conventions():
    files = sorted(FW_SRC.rglob("*.[ch]"))
    assert len(files) > 20
    for f in files:
        lines = f.read_text().splitlines()
        assert lines[0].startswith("/* ") and lines[0].rstrip().endswith("*/"), f
        for ln in lines:
            if ln.startswith("#include"):
                assert re.search(r"/\*.+\*/\s*$", ln), f"{f}: include without a reason: {ln}"
    core = "\n".join(p.read_text() for p in (FW_SRC / "core").glob("*.[ch]"))
    assert "avr/" not in re.sub(r"/\*.*?\*/", "", core, flags=re.S), "core must not use avr/"
