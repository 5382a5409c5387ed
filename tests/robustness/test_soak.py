"""Garbage on the wire, random resets and the long run, on the real firmware in the simulator
(stream mode: seeded and deterministic). CI runs seconds-long versions; `make bench` / `make
robustness` the full ones (10^6 random bytes, 10 resets, a long run)."""
import pytest

from scout_bench.robustness.garbage import run_garbage
from scout_bench.robustness.longrun import run_long, verdict
from scout_bench.robustness.resets import run_resets
from scout_bench.robustness.soak import q_des_reference

import numpy as np


def test_reference_interpolation_is_linear_and_held_outside():
    items = [(100, (0, 100) + (0,) * 4, (0,) * 6), (300, (200, -100) + (0,) * 4, (0,) * 6)]
    q = q_des_reference(items, np.array([0.0, 100, 150, 300, 900]))
    assert q[:, 0].tolist() == [0, 0, 50, 200, 200] and q[:, 1].tolist() == [100, 100, 50, -100, -100]


def check_garbage(g, n_bytes):
    assert g["random_bytes"] == n_bytes and g["flipped_frames"] > 0
    assert g["resets_bridge"] == [] and g["resets_seen_by_host"] == []       # never resets
    assert g["crc_mismatch"] == 0 and g["q_des_checked"] > 50
    assert g["q_des_err_max"] <= 1.0            # every run followed exactly the waypoints sent
    assert g["hb_gap_max_s"] <= 1.2             # the firmware's heartbeat kept its second
    assert g["stuck"] == [] and g["cycles_done"] >= 1
    c = g["counters"]
    # what it dropped is counted: the garbage as bad frames (the 200 Hz firmware takes bytes every
    # pass with slack, so its 128-byte ring need not overflow: rx_overflow is reported, not required)
    assert c["rx_bad"] > 0 and c["overruns"] == 0
    # a bit-flipped frame is never taken: nothing valid-but-unexpected reached the handlers
    assert c["rx_ignored"] == 0


def test_garbage_on_the_wire_short(sim_ready):
    check_garbage(run_garbage(30_000, share=0.5, seed=2), 30_000)


@pytest.mark.bench
def test_garbage_on_the_wire_a_million_bytes(sim_ready):
    check_garbage(run_garbage(1_000_000, share=0.5, seed=1), 1_000_000)


def check_resets(r, n):
    per = r["resets"]
    assert len(per) == n and r["resets_detected_by_host"] == n
    for x in per:
        assert x["came_back_holding"], x
        # the first pulse after the reset continues the ramp: it differs from the last whole one
        # before by at most one frame's step (speed 255 = 255 ticks of 0.5 us), like any frame
        assert x["pulse_jump_us_max"] is not None and x["pulse_jump_us_max"] <= 128.0, x
        assert x["mcusr"] & {"pin": 0x02, "watchdog": 0x08}[x["kind"]]
    assert r["interrupted_by_reset"] == n and r["stuck"] == [] and r["uploads_failed"] == []
    assert r["cycles_done"] >= r["cycles"] - n
    jumps = sorted(x["pulse_jump_us_max"] for x in per)
    assert jumps[len(jumps) // 2] <= 1.0          # most resets: the very same pulse (0.5 us ticks)


def test_random_resets_short(sim_ready):
    r = run_resets(3, seed=5)
    check_resets(r, 3)
    assert {x["kind"] for x in r["resets"]} == {"pin", "watchdog"}


@pytest.mark.bench
def test_random_resets_ten(sim_ready):
    check_resets(run_resets(10, seed=3), 10)


def test_long_run_short(sim_ready):
    r = run_long(20.0)
    assert verdict(r) == [] and r["sim_s"] >= 20.0 and r["cycles_done"] == r["cycles"] >= 5


@pytest.mark.bench
def test_long_run_ten_minutes(sim_ready):
    r = run_long(600.0)
    assert verdict(r) == [] and r["sim_s"] >= 600.0
