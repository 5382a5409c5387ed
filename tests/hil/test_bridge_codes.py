"""The bridge's lockstep codes are written once (hil_sim/bridge/protocol.h): the C includes it and
the Python reads it, so no other bridge source defines one, and the Python side's values are the
header's as a C compiler sees them (the reference: gcc's own preprocessor output)."""
import re
import subprocess
from pathlib import Path

from scout_hil import protocol

BRIDGE_SRC = Path(__file__).resolve().parents[2] / "hil_sim" / "bridge"


def test_no_other_bridge_source_defines_a_code():
    names = set(protocol.read_protocol_h())
    assert {"MSG_TICK", "SERVO_TRUNCATED", "INJECT_PORT_OPEN"} <= names
    bad = [f"{f.name}: {n}" for f in sorted(BRIDGE_SRC.glob("*.[ch]")) if f.name != "protocol.h"
           for n in re.findall(r"^\s*#\s*define\s+(\w+)", f.read_text(), re.M) if n in names]
    assert bad == []


def test_python_reads_the_values_the_compiler_sees():
    codes = protocol.read_protocol_h()
    probe = "#include \"protocol.h\"\n" + "".join(f"v_{n} = {n};\n" for n in codes)
    out = subprocess.run(["cc", "-E", "-P", "-I", str(BRIDGE_SRC), "-"], input=probe,
                         capture_output=True, text=True, check=True).stdout
    seen = {m.group(1): int(m.group(2), 0) for m in re.finditer(r"v_(\w+) = (\w+);", out)}
    assert seen == codes
    assert (protocol.TICK, protocol.TICK_REPLY, protocol.EVER) == (0x01, 0x82, 8)   # PROTOCOL.md
