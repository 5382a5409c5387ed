"""Code-generator benchmark (`make bench`): pipeline wall times with a cold model cache, the
emitted laws' operation counts and AVR code size. Writes build/bench/codegen.md and .json.

Each timing runs in a fresh subprocess with an empty cache directory, so nothing derived by an
earlier step (or an earlier run) is reused.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from scout_model.files import write_atomic

LAWS = ["psa0", "psa1", "psa2", "psa3", "psa1x4", "psa2x4", "closed"]


def _timed(code: str, cache: str) -> float:
    env = dict(os.environ, SCOUT_CACHE_DIR=cache)
    t = time.perf_counter()
    subprocess.run([sys.executable, "-c", code], check=True, env=env, stdout=subprocess.DEVNULL)
    return time.perf_counter() - t


def _avr_text_size(c_file: Path) -> int | None:
    if shutil.which("avr-gcc") is None:
        return None
    with tempfile.TemporaryDirectory() as d:
        obj = Path(d) / "law.o"
        subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-Os", "-std=c99", "-c", "-o", str(obj),
                        str(c_file)], check=True)
        out = subprocess.run(["avr-size", str(obj)], capture_output=True, text=True, check=True)
        return int(out.stdout.splitlines()[1].split()[0])


def main(out_dir="build/bench", with_arm7=True) -> dict:
    from .emit import build_program, emit_c
    from scout_model.model import load_robot
    from .program import op_counts
    out = Path(out_dir)
    res = {"machine": {"cpus": os.cpu_count()}, "pipeline": {}, "laws": {}}
    with tempfile.TemporaryDirectory() as cache:
        with tempfile.TemporaryDirectory() as gen:
            res["pipeline"]["scout3_full_s"] = _timed(
                "from scout_codegen.cli import main; "
                f"main(['emit-c', '--robot', 'scout3', '--law', 'psa1', '--out', {gen!r}])", cache)
    with tempfile.TemporaryDirectory() as cache:
        res["pipeline"]["scout3_derivation_s"] = _timed(
            "from scout_model.model import load_robot; load_robot('scout3')", cache)
    if with_arm7:
        with tempfile.TemporaryDirectory() as cache:
            res["pipeline"]["arm7_derivation_s"] = _timed(
                "from scout_model.model import load_robot; load_robot('arm7')", cache)
    robot = load_robot("scout3")
    for name in LAWS:
        t = time.perf_counter()
        lp = build_program(robot, name)
        h, c = emit_c(lp, robot.spec.digest)
        dt = time.perf_counter() - t
        ops = op_counts([e for _, e in lp.program.assign] + list(lp.u))
        with tempfile.TemporaryDirectory() as d:
            (Path(d) / "scout_law.h").write_text(h)
            (Path(d) / "scout_law.c").write_text(c)
            size = _avr_text_size(Path(d) / "scout_law.c")
        res["laws"][name] = {"emit_s": dt, "ops": dict(sorted(ops.items())),
                             "float_ops": sum(v for k, v in ops.items()), "avr_text_bytes": size}
    p = res["pipeline"]
    md = ["# Code generator benchmark", "",
          f"Cold model cache, fresh process each, {os.cpu_count()} cores.", "",
          "| step | wall (s) | goal |", "|---|---|---|",
          f"| scout3: description -> model -> psa1 law -> C/Python | {p['scout3_full_s']:.1f} | <= 20 |",
          f"| scout3: symbolic model derivation alone | {p['scout3_derivation_s']:.1f} | |"]
    if "arm7_derivation_s" in p:
        md.append(f"| arm7: symbolic model derivation | {p['arm7_derivation_s']:.1f} | <= 180 |")
    md += ["", "| law | mul | add | div | sin/cos/exp/sqrt | float ops | AVR .text (bytes) | emit (s) |",
           "|---|---|---|---|---|---|---|---|"]
    for name, r in res["laws"].items():
        o = r["ops"]
        tr = sum(o.get(k, 0) for k in ("sin", "cos", "exp", "sqrt"))
        md.append(f"| {name} | {o.get('mul', 0)} | {o.get('add', 0)} | {o.get('div', 0)} | {tr} | "
                  f"{r['float_ops']} | {r['avr_text_bytes']} | {r['emit_s']:.2f} |")
    md.append("\nOperation counts are of the emitted program (one arm, gain + control), before the "
              "C compiler's own optimisation.")
    write_atomic(out / "codegen.md", "\n".join(md) + "\n")
    write_atomic(out / "codegen.json", json.dumps(res, indent=2) + "\n")
    print("\n".join(md))
    return res


if __name__ == "__main__":
    main()
