"""Long simulator checks (`pytest -m bench`, part of `make bench`). The full figures are
`python -m scout_hil.bench` (build/bench/hil.md, hil.json); these assert the claims behind them."""

import json
import os
from pathlib import Path

import pytest

from scout_hil import bench
from scout_hil import experiment as ex

pytestmark = pytest.mark.bench
REPO = Path(__file__).resolve().parents[2]


def test_bench_speed(bridge_exe, scout_elf):
    res = bench.speed(scout_elf)
    out = REPO / "build" / "hil" / "bench.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(res, indent=2, default=bench._jsonable))
    print(json.dumps(res, indent=2, default=bench._jsonable))
    plant = res["plant_step_cpu_us"]
    assert plant["two arms, grasp"] < 100              # one 1 ms RK4 step (4 stages) in C
    assert res["lockstep_tick_test_firmware"]["driver_cpu_us"] < 100
    # with a firmware that sleeps, plant + lockstep run several times faster than real time
    assert res["two_arm_3s_test_firmware"]["x_real_time"] > 2 or os.getloadavg()[0] > 2


def test_cooperation_more_than_doubles_capacity(bridge_exe, scout_elf):
    """The study's servo numbers and speed mapping: both arms holding one object carry more
    than twice what the left arm alone carries (the closed chain braces the arms)."""
    one = ex.capacity(scout_elf, case="one", start=0.09, tol=0.01, settle=0.5, bridge=bridge_exe)
    both = ex.capacity(scout_elf, case="both", start=0.3, tol=0.01, settle=0.5, bridge=bridge_exe)
    print(f"\ncapacity: one arm {one['capacity']} kg, both arms {both['capacity']} kg")
    assert one["capacity"] and both["capacity"]
    assert both["capacity"] > 2 * one["capacity"]
