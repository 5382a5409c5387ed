"""Where the firmware's awake cycles go: `python -m scout_bench.profile`.

simavr executes every cycle the firmware is awake and skips the ones it sleeps, so the awake
cycles bound the simulator's speed (bench.py). The bridge's `--profile FILE` counts, per flash
address, the simulated cycles spent there while awake and how often the instruction ran; this
module maps the addresses to the ELF's functions (avr-nm) and interrupt vectors (avr-libc's
header for the part), and reports per function: cycles, share of the awake time, and calls
(executions of its first instruction; for an ISR, how often the interrupt was taken).

Run: python -m scout_bench.profile [--elf build/firmware/scout.elf] [--period-ms 5]
     [--case both] [--out build/bench]     -> build/bench/profile.md and profile.json
"""
from __future__ import annotations

import argparse
import bisect
import json
import re
import subprocess
import tempfile
from pathlib import Path

from scout_model.files import write_atomic

from scout_hil.bridge import parse_stats

REPO = Path(__file__).resolve().parents[2]
VECTOR_HEADER = Path("/usr/lib/avr/include/avr/iom2560.h")


def read_profile(path) -> list[tuple[int, int, int]]:
    """(byte address, cycles, executions) rows of a bridge --profile file."""
    rows = []
    for k, line in enumerate(Path(path).read_text().splitlines(), 1):
        if not line or line.startswith("#"):
            continue
        f = line.split()
        if len(f) != 3:
            raise ValueError(f"{path}:{k}: want 'address cycles executions', got {line!r}")
        rows.append((int(f[0], 16), int(f[1]), int(f[2])))
    return rows


def functions(elf) -> list[tuple[int, str]]:
    """(start byte address, name) of the ELF's text symbols, sorted."""
    out = subprocess.run(["avr-nm", "-n", "--defined-only", str(elf)], capture_output=True,
                         text=True, check=True).stdout
    syms = {}
    for line in out.splitlines():
        f = line.split()
        if len(f) == 3 and f[1] in "tTwW":
            syms.setdefault(int(f[0], 16), f[2])     # first name of an address
    return sorted(syms.items())


def vector_names(header: Path = VECTOR_HEADER) -> dict[int, str]:
    """{vector number: name} from avr-libc's `#define NAME_vect_num N` lines."""
    names = {}
    if header.exists():
        for m in re.finditer(r"#define\s+(\w+)_vect_num\s+(\d+)", header.read_text()):
            names.setdefault(int(m.group(2)), m.group(1))
    return names


def by_function(rows, elf) -> list[dict]:
    """Rows summed per function, most cycles first."""
    syms = functions(elf)
    starts = [a for a, _ in syms]
    vec = vector_names()
    acc: dict[str, dict] = {}
    for addr, cyc, n in rows:
        i = bisect.bisect_right(starts, addr) - 1
        name = syms[i][1] if i >= 0 else f"?{addr:#x}"
        e = acc.setdefault(name, {"function": name, "cycles": 0, "calls": 0})
        e["cycles"] += cyc
        if i >= 0 and addr == starts[i]:
            e["calls"] += n
    for e in acc.values():
        m = re.fullmatch(r"__vector_(\d+)", e["function"])
        if m:
            e["interrupt"] = vec.get(int(m.group(1)), "?")
    return sorted(acc.values(), key=lambda e: -e["cycles"])


def run(elf, period_ms: int | None, case: str = "both", payload: float = 0.3,
        settle: float = 1.0, **kw) -> dict:
    """The two-arm line_traj run (experiment.run_line) with the bridge's profile on; kw go to
    run_line (e.g. bridge=)."""
    from . import experiment as ex
    with tempfile.TemporaryDirectory() as d:
        prof = Path(d) / "profile.txt"
        params = {"CTRL_PERIOD_MS": period_ms} if period_ms else None
        r = ex.run_line(elf, case=case, payload=payload, settle=settle, keep=False, stats=True,
                        profile=prof, params=params, **kw)
        rows = read_profile(prof)
    st = parse_stats(r.bridge_log)
    fns = by_function(rows, elf)
    total = sum(e["cycles"] for e in fns)
    for e in fns:
        e["pct_awake"] = round(100.0 * e["cycles"] / total, 2) if total else 0.0
        e["cycles_per_sim_s"] = round(e["cycles"] / r.sim_s)
    return {"elf": str(elf), "case": case, "payload": payload,
            "period_ms": period_ms or "run_line default",
            "simulated_s": r.sim_s, "awake_cycles": total,
            "bridge_awake_cycles": st.get("awake_cycles"),
            "awake_pct": st.get("firmware_awake_pct"),
            "awake_cycles_per_sim_s": round(total / r.sim_s), "functions": fns}


def markdown(res: dict, top: int = 30) -> str:
    lines = [f"# Where the firmware's awake cycles go ({res['case']}, {res['payload']} kg, "
             f"CTRL_PERIOD_MS {res['period_ms']})", "",
             f"`python -m scout_bench.profile`; firmware `{res['elf']}`; the bridge's --profile over "
             f"the whole run ({res['simulated_s']} s simulated: boot, upload, line_traj, settle). "
             f"Awake {res['awake_pct']} % of the simulated cycles = "
             f"{res['awake_cycles_per_sim_s'] / 1e6:.2f} M cycles per simulated second. "
             "Calls: executions of the function's first instruction (for an interrupt, how "
             "often it was taken).", "",
             "| function | interrupt | cycles / sim s | share of awake | calls / sim s | cycles / call |",
             "|---|---|---|---|---|---|"]
    for e in res["functions"][:top]:
        per_call = f"{e['cycles'] / e['calls']:.0f}" if e["calls"] else ""
        lines.append(f"| {e['function']} | {e.get('interrupt', '')} | {e['cycles_per_sim_s']} | "
                     f"{e['pct_awake']} % | {e['calls'] / res['simulated_s']:.0f} | {per_call} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m scout_bench.profile", description=__doc__.split("\n")[0])
    ap.add_argument("--elf", default=str(REPO / "build" / "firmware" / "scout.elf"))
    ap.add_argument("--period-ms", type=int, default=5,
                    help="CTRL_PERIOD_MS set over the link before the run (0: run_line's default)")
    ap.add_argument("--case", default="both", choices=["one", "both"])
    ap.add_argument("--out", default=str(REPO / "build" / "bench"))
    ap.add_argument("--top", type=int, default=30)
    a = ap.parse_args(argv)
    elf = Path(a.elf)
    if not elf.exists():
        ap.error(f"{elf}: no such firmware (run `make firmware`)")
    res = run(elf, a.period_ms or None, a.case, 0.3 if a.case == "both" else 0.09)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    write_atomic(out / "profile.json", json.dumps(res, indent=2) + "\n")
    md = markdown(res, a.top)
    write_atomic(out / "profile.md", md)
    print(md)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
