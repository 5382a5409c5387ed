"""The firmware's control loop at 200 Hz (CTRL_PERIOD_MS = 5) with the fixed-point PSA law, in
the closed loop through the real firmware on simavr: a full line_traj run with both arms, zero
overruns (the firmware's own counter and flag, telemetry on) and the arms on target.
The cycle budget itself is a bench figure (`make bench`: build/bench/law_cycles.md)."""
import pytest

from scout_bench import experiment as ex
from scout_bench.update_rate import run


@pytest.fixture(scope="module")
def result(elf_200hz, bridge_exe):
    return run(elf_200hz, period_ms=5, bridge=bridge_exe)


def test_200hz_run_has_no_overrun(result):
    assert result["reset_stats_result"] == 0
    assert result["overruns"] == 0, result
    assert not result["overrun_flag_seen"]
    # every period from START to the end got its update (none skipped), and telemetry flowed
    assert abs(result["updates"] - result["expected_updates"]) <= 1, result
    assert result["telemetry_messages"] >= 15 * 3


def test_200hz_run_tracks_and_reaches_the_target(result):
    assert result["done"]
    assert result["peak_err_true_mm"] < 1e3 * ex.STUDY_PEAK["both"], result
    assert result["final_err_mm"] < 5.0, result


def test_200hz_start_up_through_the_pty_has_no_overrun_from_boot(elf_200hz, bridge_exe):
    """The host on the pseudo-terminal (its bytes written before the firmware's UART is on
    arrive as one burst at connect), parameters set, upload, run: the overrun counter, never
    reset, is 0 at the end, and no received byte was lost."""
    res = ex.run_line(elf_200hz, case="both", payload=0.3, settle=0.2, uart="pty", clock="sim",
                      bridge=bridge_exe, params={"CTRL_PERIOD_MS": 5})
    st = res.log.statuses[-1]
    assert st.period_ms == 5 and st.updates > 600
    assert st.overruns == 0 and st.rx_overflow == 0 and st.rx_bad == 0, st
    assert res.done
