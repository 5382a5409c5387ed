"""Speed figures of the simulator (`make bench`): effective clock, lockstep tick cost, plant cost.

Writes build/hil/bench.json and prints a table. Wall-clock figures depend on the machine's
load (the project's machines have 2 cores shared by every job): CPU times are given beside.
"""

import json
import os
import resource
import time
from pathlib import Path

import numpy as np
import pytest
from scout_codegen import load_robot

from scout_hil.bridge import Bridge
from scout_hil.sim import HilSim

pytestmark = pytest.mark.bench
REPO = Path(__file__).resolve().parents[2]
MS = 16_000
Q_START = [(-0.6747, -2.4951, 2.3529), (0.6747, -2.4951, 2.3529)]


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def bridge_alone(bridge_exe, fw, busy: bool, seconds: float, tick_cycles: int) -> dict:
    c0 = children_cpu()
    with Bridge(fw, bridge=bridge_exe, uart="stream") as b:
        out = b"".join(b.tick([2500] * 6, MS).uart_out for _ in range(5))
        assert out.startswith(b"BOOT")
        if busy:
            out = b"".join(b.tick([2500] * 6, MS, b"\x1bS\x00" if k == 0 else b"").uart_out
                           for k in range(3))
            assert out == b"s"
        n = int(seconds * 16e6 / tick_cycles)
        t0, p0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            b.tick([2500] * 6, tick_cycles)
        wall, driver = time.perf_counter() - t0, time.process_time() - p0
    cpu = children_cpu() - c0
    return {"firmware": "busy-polling" if busy else "sleeps when idle", "tick_us": tick_cycles / 16,
            "simulated_s": seconds, "wall_s": round(wall, 3), "x_real_time": round(seconds / wall, 1),
            "effective_MHz_wall": round(seconds * 16 / wall, 1),
            "effective_MHz_bridge_cpu": round(seconds * 16 / cpu, 1),
            "tick_wall_us": round(1e6 * wall / n, 1), "driver_cpu_us_per_tick": round(1e6 * driver / n, 1)}


def closed_loop(bridge_exe, fw, pipeline: bool, model_eval: str, seconds: float) -> dict:
    robot = load_robot("scout3")
    c0 = children_cpu()
    with HilSim(fw, robot, q0=Q_START, payload=(0.09, 0.09), pipeline=pipeline, model_eval=model_eval,
                record=False, bridge=bridge_exe) as sim:
        t0, p0 = time.perf_counter(), time.process_time()
        sim.run(seconds)
        wall, plant = time.perf_counter() - t0, time.process_time() - p0
        n = sim.k
    cpu = children_cpu() - c0
    return {"pipeline": pipeline, "model_eval": model_eval, "simulated_s": seconds,
            "wall_s": round(wall, 3), "x_real_time": round(seconds / wall, 2),
            "tick_wall_us": round(1e6 * wall / n, 1), "plant_cpu_us_per_tick": round(1e6 * plant / n, 1),
            "bridge_cpu_us_per_tick": round(1e6 * cpu / n, 1)}


def test_bench_speed(bridge_exe, test_fw):
    res = {"load_average": list(np.round(os.getloadavg(), 2)),
           "bridge": [bridge_alone(bridge_exe, test_fw, busy, 10.0, MS) for busy in (False, True)]
           + [bridge_alone(bridge_exe, test_fw, True, 10.0, 10 * MS)],
           "closed_loop_two_arms": [closed_loop(bridge_exe, test_fw, p, m, 3.0)
                                    for p, m in ((False, "step"), (True, "step"), (False, "stage"))]}
    out = REPO / "build" / "hil" / "bench.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2))
    print(json.dumps(res, indent=2))
    for r in res["bridge"]:
        assert r["x_real_time"] > 1.0
