"""Streaming on the simulated robot, the product firmware (psa1g40q, 200 Hz): 601 points over 60 s
from a CSV, far beyond the 64 the firmware stores, streamed by scout-host's link into the real
firmware on simavr (simulated time, flat out). Checked against independent references: the CSV's
own rows (the plant's end effector at each row's time), the accuracy line_traj achieves on the
same simulator, and the point count of the file. The 10-minute run is a bench figure
(`make bench`: build/bench/streaming.md)."""
import numpy as np
import pytest

from scout_bench import experiment as ex
from scout_bench.stream_run import loop_csv, run_stream

POINTS, DURATION = 601, 60.0


@pytest.fixture(scope="module")
def csv_file(tmp_path_factory):
    return loop_csv(tmp_path_factory.mktemp("stream") / "loop.csv", DURATION, POINTS)


@pytest.fixture(scope="module")
def result(elf_200hz, bridge_exe, csv_file):
    return run_stream(csv_file, elf_200hz, bridge=bridge_exe)


@pytest.fixture(scope="module")
def line_peak_mm(elf_200hz, bridge_exe):
    """line_traj with both arms at 200 Hz, no load: the accuracy the study's motion achieves."""
    r = ex.run_line(elf_200hz, case="both", payload=0.0, settle=0.2, bridge=bridge_exe,
                    params={"CTRL_PERIOD_MS": 5})
    assert r.done
    return 1e3 * r.peak_err_true


def test_every_point_of_the_file_is_executed(result, csv_file):
    rows = np.loadtxt(csv_file, delimiter=",", skiprows=1)
    assert len(rows) == POINTS
    assert result["points_taken"] == POINTS == result["points_file"]
    assert result["done"]                           # the point flagged last was reached
    assert result["traj_end_ms"] >= 1000 * rows[-1, 0]
    assert result["stream"]["points"] == POINTS


def test_no_underrun_no_overrun_on_an_idle_link(result):
    assert result["underruns"] == 0 and result["dry_telemetry"] == 0
    assert result["overruns"] == 0
    assert result["rx_overflow"] == 0 and result["rx_bad"] == 0
    assert result["stream"]["resends"] == 0
    assert result["stream"]["depth_min"] >= 60      # the queue stayed full while streaming


def test_the_end_effector_follows_the_file_as_closely_as_line_traj(result, line_peak_mm):
    assert result["rows"] == POINTS
    assert result["peak_err_mm"] <= line_peak_mm, (result["peak_err_mm"], line_peak_mm)
