"""The bridge's cycle profile (--profile, scout_bench.profile) and what it shows of the firmware.

References independent of the profile's own bookkeeping: the awake cycles the bridge counts
from simavr's sleep callback (--stats), the 1 kHz tick of Timer0 (one interrupt per simulated
millisecond), the ADC's 6 channels x 4 rounds per control update, and the main loop's rule
that only the tick and received bytes are worth a pass (firmware/src/main.c)."""
import pytest

from scout_bench import profile as prof


@pytest.fixture(scope="module")
def res(elf_200hz, bridge_exe):
    return prof.run(elf_200hz, 5, settle=0.2, bridge=bridge_exe)


def calls(res, name):
    return sum(e["calls"] for e in res["functions"] if e["function"] == name)


def test_profile_accounts_for_every_awake_cycle(res):
    # per instruction, minus what each SLEEP slept; the bridge's total is the simulated cycles
    # minus those sleeps: the two must agree to the cycle
    assert res["awake_cycles"] == res["bridge_awake_cycles"] > 0
    assert 0 < res["awake_pct"] < 100


def test_timer0_interrupts_once_per_simulated_millisecond(res):
    by_irq = {e.get("interrupt"): e for e in res["functions"] if "interrupt" in e}
    n = by_irq["TIMER0_COMPA"]["calls"]
    ms = 1000 * res["simulated_s"]
    assert ms - 10 <= n <= ms, n        # Timer0 starts a few ms into the boot (main.c)


def test_adc_interrupts_are_six_channels_times_four_rounds_per_update(res):
    updates = calls(res, "app_control_update")
    assert updates > 0.9 * 200 * (res["simulated_s"] - 0.3)     # 200 Hz from the boot's end
    assert abs(calls(res, "__vector_29") - 24 * updates) <= 24 + 24, (calls(res, "__vector_29"), updates)


def test_only_the_tick_and_received_bytes_cost_a_main_loop_pass(res):
    # watchdog_kick runs once per pass; the ADC alone wakes the core ~4800 times a second
    passes = calls(res, "watchdog_kick")
    rx = calls(res, "__vector_25")                 # USART0_RX: one per received byte
    ms = 1000 * res["simulated_s"]
    assert calls(res, "__vector_29") > 4 * ms
    assert passes <= 2 * ms + 2 * rx, (passes, ms, rx)
