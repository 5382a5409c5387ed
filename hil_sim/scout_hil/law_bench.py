"""Cycles and accuracy of each generated control law, measured on the simulated ATmega2560.

For each law: emit it (scout_codegen), build firmware/bench/law_bench.c around it with avr-gcc
-Os, run it on simavr through the bridge, time every call of scout_law_control by marker PA1
(cycle-stamped edges), read the MCU's own outputs back from RAM, and compare them with the
exact SDRE (a Riccati solve at the same state) on the accuracy set of `scout-codegen accuracy`:
the trajectory's states with joint errors U(+-0.1) rad and velocity errors U(+-0.5) rad/s.
Error metric: |u_fb - u_fb,exact| / |u_fb,exact|, u_fb = u - u_add (the feedback part; u_add =
g(q) + Coulomb at qd_des is the same model in every law). Writes build/bench/law_cycles.md/.json.

Run: python -m scout_hil.law_bench [--laws psa1,psa1g40q,...]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from scout_codegen.accuracy import test_states
from scout_codegen.emit import build_program, description_digest, emit_c, law_op_counts
from scout_codegen.laws import make_law
from scout_codegen.model import load_robot
from scout_codegen.emit_units import QD_UNITS, Q_UNITS, U_UNITS
from scout_codegen.outputs import write_atomic
from scout_codegen.sdc import u_add

from .bridge import Bridge

REPO = Path(__file__).resolve().parents[2]
HARNESS = REPO / "firmware" / "bench" / "law_bench.c"
DEFAULT_LAWS = ["psa1", "psa2", "psa1x4", "psa1g40", "psa1g40q", "closed"]
F_CPU = 16_000_000


def to_units(X) -> np.ndarray:
    """States in the link's integer units (1e-4 rad, 1e-3 rad/s), as the firmware holds them."""
    X = np.asarray(X, float)
    n = X.shape[1] // 2
    scale = np.array([Q_UNITS] * n + [QD_UNITS] * n, float)
    return np.clip(np.rint(X * scale), -32767, 32767).astype(int)


def _states_header(X, XD) -> str:
    def rows(A):
        return ",\n".join("  {" + ", ".join(str(int(v)) for v in r) + "}" for r in to_units(A))
    return (f"#include <avr/pgmspace.h>\n#include <stdint.h>\n#define BENCH_N {len(X)}\n"
            f"static const int16_t bench_x[BENCH_N][{X.shape[1]}] PROGMEM = {{\n{rows(X)}\n}};\n"
            f"static const int16_t bench_xdes[BENCH_N][{X.shape[1]}] PROGMEM = {{\n{rows(XD)}\n}};\n")


def _symbol(elf: Path, name: str) -> int:
    out = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] == name:
            return int(parts[0], 16) & 0xFFFF      # data space address (0x800000 offset dropped)
    raise RuntimeError(f"{name} not found in {elf}")


def _size(obj: Path) -> tuple[int, int]:
    """(flash, RAM) of an object: .rodata, .data and .bss all take RAM on the AVR."""
    out = subprocess.run(["avr-size", "-A", str(obj)], capture_output=True, text=True, check=True).stdout
    sec = {p[0]: int(p[1]) for p in (l.split() for l in out.splitlines()) if len(p) >= 2 and p[1].isdigit()}
    ram = sum(v for k, v in sec.items() if k.startswith((".data", ".bss", ".rodata")))
    flash = sum(v for k, v in sec.items() if k.startswith((".text", ".progmem", ".data", ".rodata")))
    return flash, ram


def measure(robot, law_name: str, X, XD, workdir: Path) -> dict:
    lp = build_program(robot, law_name)
    h, c = emit_c(lp, description_digest(robot, law_name, {}))
    d = workdir / law_name
    d.mkdir(parents=True, exist_ok=True)
    (d / "scout_law.h").write_text(h)
    (d / "scout_law.c").write_text(c)
    (d / "law_states.h").write_text(_states_header(X, XD))
    flags = ["-mmcu=atmega2560", f"-DF_CPU={F_CPU}UL", "-Os", "-std=gnu11", "-Wall", "-Wextra", "-Werror",
             f"-I{d}"]
    subprocess.run(["avr-gcc", *flags, "-c", "-o", str(d / "law.o"), str(d / "scout_law.c")], check=True)
    elf = d / "bench.elf"
    subprocess.run(["avr-gcc", *flags, "-o", str(elf), str(HARNESS), str(d / "law.o"), "-lm"], check=True)
    flash, ram = _size(d / "law.o")
    starts, cycles = {}, []
    done = False
    with Bridge(elf, uart="stream") as br:
        for _ in range(20000):                       # bounded: 20 simulated seconds at most
            r = br.tick([0] * 6, cycles=160000)
            for cyc, idx, level in r.markers:
                if idx == 1 and level:
                    starts[1] = cyc
                elif idx == 1 and not level and 1 in starts:
                    cycles.append(cyc - starts.pop(1))
                elif idx == 0 and level:
                    done = True
            if done:
                break
        if not done:
            raise RuntimeError(f"{law_name}: bench firmware did not finish")
        raw = br.peek(_symbol(elf, "bench_u"), len(X) * robot.n * 2)
    U = np.frombuffer(raw, dtype="<i2").reshape(len(X), robot.n).astype(float) / U_UNITS
    exact = make_law(robot, "exact")
    err = []
    for x, xd, u in zip(X, XD, U):
        ua = u_add(robot, x, qd_coulomb=xd[robot.n:])
        fb_exact = -exact.gain(x) @ (x - xd)
        err.append(np.linalg.norm((u - ua) - fb_exact) / np.linalg.norm(fb_exact))
    cyc = np.array(cycles)
    ops = law_op_counts(lp)
    return {"law": law_name, "calls": len(cyc), "cycles_median": float(np.median(cyc)),
            "cycles_max": int(cyc.max()), "ms_two_arms_max": 2 * cyc.max() / F_CPU * 1e3,
            "error_median": float(np.median(err)), "error_p95": float(np.percentile(err, 95)),
            "error_max": float(np.max(err)), "flash_bytes": flash, "ram_bytes": ram,
            "float_ops": int(sum(ops.values())), "meta": {k: v for k, v in lp.meta.items() if k != "expansion"}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--laws", default=",".join(DEFAULT_LAWS))
    ap.add_argument("--robot", default="scout3")
    ap.add_argument("--traj", default="line_traj")
    ap.add_argument("--out", default=str(REPO / "build" / "bench"))
    args = ap.parse_args(argv)
    robot = load_robot(args.robot)
    _, Xd, Xm = test_states(robot, args.traj, 61, 1)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.laws.split(","):
            rows.append(measure(robot, name, Xm, Xd, Path(tmp)))
            print(f"{name}: {rows[-1]['cycles_max']} cycles worst per arm, "
                  f"error max {rows[-1]['error_max']:.3%}", flush=True)
    md = [f"# Control-law cost on the simulated ATmega2560 ({args.robot}, accuracy set of {args.traj})", "",
          "One call of scout_law_control (one arm: gain, feedback, gravity, Coulomb compensation), "
          "timed by marker PA1 on simavr at 16 MHz over the 61 perturbed states of "
          "`scout-codegen accuracy` (joint errors U(+-0.1) rad, velocity errors U(+-0.5) rad/s, "
          "seed 1); error = |u_fb - u_fb,exact| / |u_fb,exact| against a Riccati solve at the "
          "same state, from the MCU's own outputs. Both arms = 2 calls. psa1 (one expansion point, "
          "straight-line float code after CSE) is the naive baseline.", "",
          "| law | cycles median | cycles worst | both arms worst (ms) | error median | error max | law flash (B) | law RAM (B) | float ops |",
          "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['law']} | {r['cycles_median']:.0f} | {r['cycles_max']} | {r['ms_two_arms_max']:.2f} | "
                  f"{r['error_median']:.3%} | {r['error_max']:.3%} | {r['flash_bytes']} | {r['ram_bytes']} | {r['float_ops']} |")
    out = Path(args.out)
    write_atomic(out / "law_cycles.md", "\n".join(md) + "\n")
    write_atomic(out / "law_cycles.json", json.dumps(rows, indent=2) + "\n")
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
