"""`make bench`: flash, static RAM and cycles per control update (both arms) on the simulated
ATmega2560, measured with the marker pins, for each law configuration the generator offers.
Writes build/bench/firmware.md and build/bench/firmware.json."""
import json
import os
import re
import statistics
import subprocess

import pytest

from fwtest import BUILD, ROOT, START_POSE, line_items, parse, run_sim

DEFAULT_LAWS = ["psa0", "psa1", "psa2", "psa3", "psa1x4", "psa2x4", "closed"]


def offered_laws():
    if os.environ.get("SCOUT_BENCH_LAWS"):
        return os.environ["SCOUT_BENCH_LAWS"].split(",")
    try:
        import sys
        sys.path.insert(0, str(ROOT / "codegen"))
        from scout_codegen.bench import LAWS
        return list(LAWS)
    except Exception:
        return DEFAULT_LAWS


def schedule(mav, items, traj_id=1):
    host = mav.MAVLink(None, srcSystem=255, srcComponent=190)
    sched = [(t, mav.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(host))
             for t in range(50, 8000, 200)]
    # the study's period (the firmware's default is 5 ms): every law, psa1 included, at 50 ms
    sched.append((70, mav.MAVLink_param_set_message(1, 1, b"CTRL_PERIOD_MS", 50.0, 9).pack(host)))
    sched.append((100, mav.MAVLink_scout_traj_count_message(1, 1, traj_id, len(items), 0.0)
                  .pack(host)))
    for k, (t, q, ff) in enumerate(items):  # in order, each after its request
        sched.append((150 + 60 * k, mav.MAVLink_scout_traj_item_message(
            1, 1, traj_id, k, t, q, ff).pack(host)))
    start_at = 150 + 60 * len(items) + 100
    sched.append((start_at, mav.MAVLink_scout_command_message(1, 1, 1, 1, traj_id).pack(host)))
    return sched, start_at


@pytest.mark.bench
def test_bench_laws(harness, mav):
    out_dir = BUILD / "bench"
    out_dir.mkdir(parents=True, exist_ok=True)
    items = line_items(20, 3000)
    rows = []
    for law in offered_laws():
        build = BUILD / "bench" / f"fw-{law}"
        proc = subprocess.run(["make", "-s", "-C", str(ROOT), "firmware", f"LAW={law}",
                               f"BUILD={build.relative_to(ROOT)}"], capture_output=True, text=True)
        m = re.search(r"flash (\d+) B .* static RAM (\d+) B", proc.stdout)
        row = {"law": law, "flash_bytes": int(m.group(1)) if m else None,
               "ram_bytes": int(m.group(2)) if m else None, "built": proc.returncode == 0}
        if not row["built"]:
            row["error"] = (proc.stderr.strip().splitlines() or ["?"])[-1]
            rows.append(row)
            continue
        sched, start_at = schedule(mav, items)
        _, uart, _, marks = run_sim(harness, start_at + 3400, START_POSE, sched,
                                    elf=build / "firmware" / "scout.elf")
        run_from = start_at * 16000
        upd = [w for r, w in marks[0] if r >= run_from]
        law_c = [w for r, w in marks[1] if r >= run_from]
        st = [m for m in parse(mav, uart) if m.get_type() == "SCOUT_STATUS"]
        row.update({
            "updates_measured": len(upd),
            "update_cycles_median": int(statistics.median(upd)) if upd else None,
            "update_cycles_max": max(upd) if upd else None,
            "law_cycles_median": int(statistics.median(law_c)) if law_c else None,
            "law_cycles_max": max(law_c) if law_c else None,
            "update_ms_max": round(max(upd) / 16000, 3) if upd else None,
            "overruns": st[-1].overruns if st else None,
            "stack_free_bytes": st[-1].stack_free if st else None,
        })
        rows.append(row)
    (out_dir / "firmware.json").write_text(json.dumps(rows, indent=2) + "\n")
    lines = ["# Firmware resources and control-update cost (simulated ATmega2560, 16 MHz)", "",
             "One update = potentiometers, estimator, interpolation, law for both arms, "
             "feed-forward, speed map, servo commands (marker PA0); law = PA1. Period 50 ms, "
             "line trajectory of 20 waypoints in 3 s, constant potentiometer voltages "
             "(no plant).", "",
             "| law | flash B | static RAM B | update cycles median / max | ms max | "
             "law cycles median / max | overruns | stack free B |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if not r["built"]:
            lines.append(f"| {r['law']} | {r['flash_bytes']} | {r['ram_bytes']} | "
                         f"not built: {r['error']} | | | | |")
            continue
        lines.append(f"| {r['law']} | {r['flash_bytes']} | {r['ram_bytes']} | "
                     f"{r['update_cycles_median']} / {r['update_cycles_max']} | "
                     f"{r['update_ms_max']} | {r['law_cycles_median']} / {r['law_cycles_max']} | "
                     f"{r['overruns']} | {r['stack_free_bytes']} |")
    (out_dir / "firmware.md").write_text("\n".join(lines) + "\n")
    print("\n" + "\n".join(lines))
    psa1 = [r for r in rows if r["law"] == "psa1"]
    assert not psa1 or (psa1[0]["built"] and psa1[0]["updates_measured"] > 50)
