"""The bad-input catalogue: what a user can get wrong, and the exact error scout-host prints.

Each case is a command line (files it names are written first into an empty folder, the working
directory), the exit status, and the exact first line of stderr. `check_case` runs one in-process
and also asserts that nothing was written (the folder holds only the case's own files afterwards)
and, for the offline cases, that no simulator was started (nothing sent). The robot cases
(`needs_robot`) run against a simulator given with --port; what they must leave untouched is the
firmware's parameter table (read back after the refusal).

Robot descriptions are catalogued by tests/model/test_robot_loader.py (every defect class of
the loader); here are the ones a user reaches through scout-host.
"""
from __future__ import annotations

import contextlib
import io
import os
from dataclasses import dataclass, field
from pathlib import Path

E = "scout-host: error: "
BAD_ROBOT = """name = "bad"
description = "missing everything"
gravity = [0.0, 0.0]
"""


def _ihex(*chunks) -> str:
    """Intel hex text of (address, bytes) chunks (16-byte records, extended linear addresses)."""
    lines, upper = [], None
    for addr, data in chunks:
        for i in range(0, len(data), 16):
            a, part = addr + i, data[i:i + 16]
            if a >> 16 != upper:
                upper = a >> 16
                rec = bytes([2, 0, 0, 4, upper >> 8, upper & 0xFF])
                lines.append(":" + (rec + bytes([-sum(rec) & 0xFF])).hex().upper())
            rec = bytes([len(part), (a >> 8) & 0xFF, a & 0xFF, 0]) + part
            lines.append(":" + (rec + bytes([-sum(rec) & 0xFF])).hex().upper())
    return "\n".join(lines + [":00000001FF"]) + "\n"


def _vectors(n: int) -> bytes:
    """n avr-gcc vectors (JMP 0x100) and start-up code after them (eor r1, r1)."""
    return bytes.fromhex("0c948000") * n + bytes.fromhex("1124")


HEX_2560 = _ihex((0, _vectors(57)))                     # a valid (if useless) ATmega2560 image
HEX_328P = _ihex((0, _vectors(26)))                     # built for an ATmega328P
HEX_INTO_BOOTLOADER = _ihex((0, _vectors(57)), (0x3E000, bytes(16)))


@dataclass(frozen=True)
class Case:
    name: str
    category: str
    argv: tuple
    code: int
    stderr: str                                  # the exact first line of stderr ({port}: the
                                                 # robot's port)
    files: dict = field(default_factory=dict)    # name -> text, written before the command
    needs_robot: bool = False                    # --port PORT appended; parameters must not change


CASES = [
    # -- trajectory files -----------------------------------------------------------------
    Case("csv_missing_file", "trajectory file", ("run", "nope.csv"), 2,
         E + "nope.csv: cannot read: No such file or directory"),
    Case("csv_not_a_number", "trajectory file", ("run", "a.csv"), 2,
         E + "a.csv: line 3 (point 1): column 2: expected a number, got 'abc'",
         {"a.csv": "t,x,y,z\n0,0.1,0,0.15\n1,abc,0,0.2\n"}),
    Case("csv_time_backwards", "trajectory file", ("run", "b.csv"), 2,
         E + "b.csv: line 4 (point 2): time 0.5 s is not after the previous point's 1.0 s (times "
             "must increase strictly)",
         {"b.csv": "t,x,y,z\n0,0.1,0,0.15\n1,0.1,0,0.2\n0.5,0.1,0,0.25\n"}),
    Case("csv_first_time_not_zero", "trajectory file", ("run", "c.csv"), 2,
         E + "c.csv: line 2 (point 0): the first point's time must be 0 s, got 1.0 s",
         {"c.csv": "t,x,y,z\n1,0.1,0,0.15\n2,0.1,0,0.2\n"}),
    Case("csv_one_point", "trajectory file", ("run", "d.csv"), 2,
         E + "d.csv: points: need at least 2 points (t, x, y, z), got 1",
         {"d.csv": "t,x,y,z\n0,0.1,0,0.15\n"}),
    Case("csv_infinite", "trajectory file", ("run", "e.csv"), 2,
         E + "e.csv: line 3 (point 1): column 3 (y): must be finite, got inf",
         {"e.csv": "t,x,y,z\n0,0.1,0,0.15\n1,0.1,inf,0.2\n"}),
    Case("csv_ragged", "trajectory file", ("run", "f.csv"), 2,
         E + "f.csv: line 3 (point 1): expected 4 numbers (t and 3 coordinates, as in the first "
             "point), got 3",
         {"f.csv": "t,x,y,z\n0,0.1,0,0.15\n1,0.1,0.2\n"}),
    Case("toml_not_toml", "trajectory file", ("run", "g.toml"), 2,
         E + "g.toml: not valid TOML: Expected '=' after a key in a key/value pair (at line 1, "
             "column 6)",
         {"g.toml": "this is not toml\n"}),
    Case("toml_unknown_field", "trajectory file", ("run", "h.toml"), 2,
         E + "h.toml: speed: unknown field (allowed: angle, angular_velocity, description, "
             "duration, name, position, robot, start, start_angle, velocity)",
         {"h.toml": "speed = 3\n"}),
    Case("toml_bad_expression", "trajectory file", ("run", "i.toml"), 2,
         E + "i.toml: position[0]: unknown symbol(s) ['s']; only t is allowed",
         {"i.toml": 'duration = 2.0\nposition = ["0.1 + s", "0", "0.2"]\n'}),
    # -- unreachable points -----------------------------------------------------------------
    Case("point_out_of_reach", "unreachable point", ("run", "far.csv"), 2,
         E + "trajectory refused, nothing sent: far: left arm: waypoint 2 (t = 2.000 s): point "
             "[0.6, -0.08, 0.2] (arm base frame) is out of reach: 0.621 m from the shoulder, the "
             "arm spans 0.110 to 0.310 m",
         {"far.csv": "t,x,y,z\n0,0.1,0,0.15\n1,0.12,0,0.22\n2,0.6,0,0.2\n3,0.1,0,0.15\n"}),
    # (more than the firmware's 64 waypoints are streamed; finer than its millisecond is not)
    Case("too_many_waypoints", "unreachable point", ("run", "line_traj", "--points", "4000"), 2,
         E + "trajectory refused, nothing sent: line_traj: waypoint 3 (t = 0.002 s): less than "
             "1 ms after waypoint 2 (the firmware's time unit): use fewer --points"),
    # -- command-line arguments ---------------------------------------------------------------
    Case("negative_load", "command line", ("run", "line_traj", "--load", "-1"), 2,
         E + "trajectory refused, nothing sent: --load -1.0: expected a mass >= 0 kg"),
    Case("one_waypoint", "command line", ("run", "line_traj", "--points", "1"), 2,
         E + "trajectory refused, nothing sent: --points 1: need at least 2 waypoints"),
    Case("qbar_not_numbers", "command line", ("run", "line_traj", "--qbar", "x", "1"), 2,
         E + "--qbar x: expected a number or w1,w2,w3"),
    Case("unknown_robot", "command line", ("run", "line_traj", "--robot", "r2d2"), 2,
         E + "r2d2: no such robot description (known: arm7, planar3, scout3, scout3_flex)"),
    Case("bad_robot_file", "robot description", ("run", "line_traj", "--robot", "bad.toml"), 2,
         E + "bad.toml: dh: missing field", {"bad.toml": BAD_ROBOT}),
    Case("out_not_empty", "command line", ("run", "line_traj", "--out", "full"), 2,
         E + "--out full: exists and is not empty (choose another folder)",
         {"full/keep.txt": "mine\n"}),
    Case("params_odd", "command line", ("params", "set", "TELEM_RATE_HZ"), 2,
         E + "params set takes NAME VALUE pairs"),
    Case("params_not_a_number", "command line", ("params", "set", "TELEM_RATE_HZ", "fast"), 2,
         E + "TELEM_RATE_HZ: 'fast' is not a number"),
    Case("sign_key_missing", "command line", ("params", "get", "--sign-key", "k.key"), 2,
         E + "signing key file k.key does not exist (make one with `scout-host signing keygen "
             "FILE`)"),
    Case("sign_key_not_hex", "command line", ("params", "get", "--sign-key", "k.key"), 2,
         E + "signing key file k.key: expected 64 hexadecimal digits (a 32-byte key) on one "
             "line, found 6 characters", {"k.key": "secret\n"}),
    Case("missing_port", "command line", ("params", "get", "--port", "/dev/ttyNOPE"), 2,
         E + "serial port /dev/ttyNOPE does not exist (is the Mega plugged in? try: ls "
             "/dev/ttyACM* /dev/ttyUSB*)"),
    # -- firmware images (scout-host flash, make flash): refused before the port is touched ----
    Case("flash_not_hex", "firmware image", ("flash", "--port", "/dev/ttyNOPE", "--hex", "a.hex"),
         2, E + "a.hex line 1: not Intel hex (a record starts with ':', this line with 'this is not ')",
         {"a.hex": "this is not a hex file\n"}),
    Case("flash_damaged_hex", "firmware image", ("flash", "--port", "/dev/ttyNOPE", "--hex", "b.hex"),
         2, E + "b.hex line 1: checksum mismatch (the file is damaged)",
         {"b.hex": HEX_2560.replace(HEX_2560[9:11], "FF" if HEX_2560[9:11] != "FF" else "00", 1)}),
    Case("flash_other_mcu", "firmware image", ("flash", "--port", "/dev/ttyNOPE", "--hex", "c.hex"),
         2, E + "c.hex: its vector table has 26 entries: built for ATmega328P / ATmega168, not the "
                "ATmega2560 (57 vectors; build with -mmcu=atmega2560)", {"c.hex": HEX_328P}),
    Case("flash_too_large", "firmware image", ("flash", "--port", "/dev/ttyNOPE", "--hex", "d.hex"),
         2, E + "d.hex: the image reaches 0x3E00F, beyond the application section "
                "(0x00000-0x3DFFF, 253952 bytes): the top 8 KiB hold the stock bootloader, which "
                "the upload would overwrite or be refused", {"d.hex": HEX_INTO_BOOTLOADER}),
    Case("flash_missing_port", "firmware image", ("flash", "--port", "/dev/ttyNOPE", "--hex", "e.hex"),
         2, E + "serial port /dev/ttyNOPE does not exist (is the Mega plugged in? try: ls "
                "/dev/ttyACM* /dev/ttyUSB*)", {"e.hex": HEX_2560}),
    Case("flash_no_bootloader", "firmware image", ("flash", "--hex", "f.hex"), 3,
         E + "flashing f.hex on {port} failed: no bootloader answered: is this the Mega 2560's "
             "port, with its stock bootloader? It answers only for ~1 s after a reset: if "
             "auto-reset is disabled (RESET-EN cut, or a capacitor on RESET), press RESET just "
             "before flashing", {"f.hex": HEX_2560}, needs_robot=True),
    Case("sim_board_not_flashed", "firmware image",
         ("run", "line_traj", "--sim-board", "stock", "--sim-flash", "new.flash"), 2,
         E + "the simulated board's flash new.flash holds no program (erased as shipped): flash "
             "it first with `scout-host flash --sim --sim-flash new.flash`"),
    # -- parameter values (on a robot: the firmware refuses, nothing changes) ------------------
    Case("param_out_of_range", "parameter value", ("params", "set", "TELEM_RATE_HZ", "500"), 2,
         E + "the firmware refused TELEM_RATE_HZ = 500 and kept 20 (out of range, inconsistent "
             "with the other channel parameters, or a run is in progress)", needs_robot=True),
    Case("param_not_integral", "parameter value", ("params", "set", "CTRL_PERIOD_MS", "12.5"), 2,
         E + "the firmware refused CTRL_PERIOD_MS = 12.5 and kept 5 (out of range, inconsistent "
             "with the other channel parameters, or a run is in progress)", needs_robot=True),
    Case("param_inconsistent", "parameter value", ("params", "set", "L1_Q_MIN", "2"), 2,
         E + "the firmware refused L1_Q_MIN = 2 and kept -1.5708 (out of range, inconsistent "
             "with the other channel parameters, or a run is in progress)", needs_robot=True),
    Case("param_unknown", "parameter value", ("params", "set", "WARP_SPEED", "9"), 2,
         E + "WARP_SPEED: no such parameter (scout-host params get lists them)", needs_robot=True),
    Case("param_nan", "parameter value", ("params", "set", "L1_U_LIMIT", "nan"), 2,
         E + "L1_U_LIMIT = nan: not a finite number", needs_robot=True),
    Case("param_second_refused", "parameter value",
         ("params", "set", "WP_LEAD_MS", "5000", "TELEM_RATE_HZ", "10"), 2,
         E + "the firmware refused WP_LEAD_MS = 5000 and kept 0 (out of range, inconsistent "
             "with the other channel parameters, or a run is in progress)", needs_robot=True),
]


def run_case(case: Case, folder: Path, port: str | None = None):
    """Run one case in `folder` (its files written first). Returns (code, stderr, files after,
    simulators started)."""
    from scout_host import cli, simulator
    for name, text in case.files.items():
        p = folder / name
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    argv = list(case.argv) + (["--port", port] if case.needs_robot else [])
    started = []
    real_start = simulator.Simulator.start

    def spy(self):
        started.append(self)
        return real_start(self)
    err, out = io.StringIO(), io.StringIO()
    cwd = os.getcwd()
    simulator.Simulator.start = spy
    try:
        os.chdir(folder)
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
            try:
                code = cli.main(argv)
            except SystemExit as e:          # argparse
                code = e.code
    finally:
        os.chdir(cwd)
        simulator.Simulator.start = real_start
    files = sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file())
    return code, err.getvalue(), files, len(started)


def check_case(case: Case, folder: Path, port: str | None = None) -> list[str]:
    """What is wrong with the case's outcome (empty: as catalogued)."""
    code, err, files, started = run_case(case, folder, port)
    bad = []
    if code != case.code:
        bad.append(f"exit {code}, catalogued {case.code}")
    first = err.splitlines()[0] if err else ""
    expected = case.stderr.replace("{port}", port or "")
    if first != expected:
        bad.append(f"stderr {first!r}, catalogued {expected!r}")
    if "Traceback" in err:
        bad.append("a traceback")
    if files != sorted(case.files):
        bad.append(f"files written: {sorted(set(files) - set(case.files))}")
    if started and not case.needs_robot:
        bad.append("a simulator was started (something was sent)")
    return bad


def param_table(port: str) -> dict:
    """Every firmware parameter, read over `port` (to show a refusal changed nothing)."""
    from scout_host.link import Link, params
    link = Link(port)
    try:
        link.connect(10.0)
        return params.get_all(link)
    finally:
        link.close()


def run_catalogue(port: str, root: Path) -> dict:
    """Every case, each in its own folder under root; the robot cases against `port` with the
    parameter table compared before and after. Returns per-case problems (empty lists: fine)."""
    before = param_table(port)
    out = {}
    for k, case in enumerate(CASES):
        folder = root / f"{k:02d}-{case.name}"
        folder.mkdir(parents=True)
        out[case.name] = check_case(case, folder, port)
    after = param_table(port)
    changed = sorted(n for n in before if before[n] != after.get(n))
    return {"cases": out, "params_changed": changed,
            "categories": sorted({c.category for c in CASES})}
