"""`python -m scout_bench.robustness` (what `make robustness` runs): every robustness check on the
real firmware in the simulator, one table in build/robustness/results.md and .json.

  --quick                 seconds-long versions (what CI's tests run)
  --garbage-bytes N       random bytes into the UART during trajectories (default 1 000 000)
  --resets N              random resets during runs (default 10)
                          (reset_cost: each kind of reset on the direct and the stock board)
  --trials N              uploads per error rate through the fault proxy (default 10)
  --long-seconds S        simulated seconds of the long run (default 600; the goal is 3600)
  --only a,b              garbage, faults, resets, reset_cost, long, bad_inputs; the others are
                          taken from the previous results.json in --out (marked "reused")

The fuzzing and signing figures come from `make fuzz` (build/robustness/fuzz.json) and
tests/robustness/test_signing_simavr.py (build/robustness/signing.json), which the make target
runs first; they are included when present. Wall-clock figures are noisy under load: the load
average is recorded beside them.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from .report import markdown, table_rows

SECTIONS = ("garbage", "faults", "resets", "reset_cost", "long", "bad_inputs")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scout_bench.robustness", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--garbage-bytes", type=int, default=1_000_000)
    ap.add_argument("--resets", type=int, default=10)
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--long-seconds", type=float, default=600.0)
    ap.add_argument("--only", default=",".join(SECTIONS))
    ap.add_argument("--out", default="build/robustness")
    ap.add_argument("--elf", default=None)
    a = ap.parse_args(argv)
    if a.quick:
        a.garbage_bytes, a.resets, a.trials, a.long_seconds = 20_000, 2, 2, 15.0
    only = [s for s in a.only.split(",") if s]
    unknown = set(only) - set(SECTIONS)
    if unknown:
        ap.error(f"--only: unknown section(s) {sorted(unknown)} (known: {', '.join(SECTIONS)})")
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    res = {"started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
           "load_avg_start": [round(x, 2) for x in os.getloadavg()], "args": vars(a)}
    prev_file = out / "results.json"
    prev = json.loads(prev_file.read_text()) if prev_file.exists() else {}
    for sec in SECTIONS:
        if sec not in only and sec in prev:
            res[sec] = dict(prev[sec], reused=f"from the run of {prev.get('started')}")
    for sec in only:
        t0 = time.perf_counter()
        print(f"robustness: {sec} ...", file=sys.stderr, flush=True)
        res[sec] = run_section(sec, a)
        res[sec]["section_wall_s"] = round(time.perf_counter() - t0, 1)
        res[sec]["load_avg_end"] = round(os.getloadavg()[0], 2)
    for name in ("fuzz", "signing"):
        f = out / f"{name}.json"
        if f.exists():
            res[name] = json.loads(f.read_text())
    res["table"] = table_rows(res)
    res["load_avg_end"] = [round(x, 2) for x in os.getloadavg()]
    from scout_model.files import write_atomic
    write_atomic(out / "results.json", json.dumps(res, indent=2, default=str) + "\n")
    write_atomic(out / "results.md", markdown(res))
    print((out / "results.md").read_text())
    lost = [r["test"] for r in res["table"] if not r["ok"]]
    if lost:
        print(f"robustness: NOT as required: {', '.join(lost)}", file=sys.stderr)
    return 1 if lost else 0


def run_section(sec: str, a) -> dict:
    if sec == "garbage":
        from .garbage import run_garbage
        return run_garbage(a.garbage_bytes, elf=a.elf)
    if sec == "faults":
        from .flaky_link import run_flaky
        return run_flaky(trials=a.trials, elf=a.elf)
    if sec == "resets":
        from .resets import run_resets
        return run_resets(a.resets, elf=a.elf)
    if sec == "reset_cost":
        from .reset_cost import LOADS, run_reset_cost
        return run_reset_cost(elf=a.elf, loads=LOADS[1:2] if a.quick else LOADS)
    if sec == "long":
        from .longrun import run_long
        return run_long(a.long_seconds, elf=a.elf)
    if sec == "bad_inputs":
        import scout_hil
        from .bad_inputs import run_catalogue
        run = scout_hil.start(a.elf, uart="pty", pace=1.0)
        try:
            with tempfile.TemporaryDirectory() as d:
                return run_catalogue(run.port, Path(d))
        finally:
            run.stop()
    raise ValueError(sec)


if __name__ == "__main__":
    sys.exit(main())
