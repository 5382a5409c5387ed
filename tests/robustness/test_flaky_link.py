"""scout-host's own link code through the fault proxy (a pty relay with seeded byte faults) to the
simulated firmware paced to real time: uploads complete with the right CRC or fail saying why;
a whole `scout-host run` over a noisy link reports link quality in its summary; a reset of the
MCU during a run is detected and reported."""
import json
import subprocess
import sys
import time

import pytest

from scout_bench.faultlink import FaultProxy, FaultSpec
from scout_bench.robustness.flaky_link import run_check, trial_rate


def test_uploads_clean_and_at_ten_percent(sim_pty):
    clean = trial_rate(sim_pty.port, 0.0, 2, seed=1)
    assert clean["ok"] == 2 and clean["failed"] == [] and clean["retries"] == [0, 0]
    assert clean["run"]["started"] and clean["run"]["q_des_err_max"] <= 1.0
    assert clean["link"]["invalid_frames"] == 0
    # 1 % of the bytes hit (the five kinds alike): an item and its request both arrive whole
    # ~65 % of the time; the host's quick resends and the firmware's re-request carry it through
    noisy = trial_rate(sim_pty.port, 0.01, 1, seed=5)
    assert noisy["ok"] == 1, noisy["failed"]
    # 10 %: an upload completes (the CRC equal) or fails naming the link quality it measured
    bad = trial_rate(sim_pty.port, 0.10, 1, seed=2)
    assert bad["ok"] + len(bad["failed"]) == 1
    for why in bad["failed"]:
        assert why.startswith(("trajectory upload: no answer to",
                               "the firmware rejected the upload (item")), why
        assert "; link quality measured: " in why and " messages sent answered (" in why, why
    f = bad["faults"]
    assert all(f["up"][k] + f["down"][k] > 0 for k in ("drop", "corrupt", "duplicate", "reorder",
                                                         "delay"))


def cli(*args, timeout=240):
    return subprocess.run([sys.executable, "-m", "scout_host", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout)


def test_scout_host_run_over_a_noisy_link_reports_link_quality(sim_pty, tmp_path):
    with FaultProxy(sim_pty.port, FaultSpec.uniform(0.002, seed=3),
                    FaultSpec.uniform(0.002, seed=4)) as proxy:
        r = cli("run", "line_traj", "--port", proxy.path, "--out", tmp_path / "run", "--no-plots",
                "--tolerance-mm", "60")
        faults = proxy.counts()
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert r.returncode == 0, r.stdout + r.stderr
    assert s["outcome"] == "success" and s["upload"]["crc"]
    k = s["link"]
    hit = sum(faults["down"][x] for x in ("drop", "corrupt", "duplicate", "reorder"))
    assert hit > 0 and k["invalid_frames"] + k["lost_frames"] > 0
    # round trips timed by Karn's rule: every exchange of the upload (COUNT, 20 items) but those
    # a resend made ambiguous (one resend spoils one at most)
    assert k["rtt_samples"] >= 21 - k["retries"] and k["rtt_ms_median"] > 0
    assert "link: " in (tmp_path / "run" / "summary.txt").read_text()


def test_scout_host_run_reports_a_reset_of_the_mcu(sim_pty, tmp_path):
    p = subprocess.Popen([sys.executable, "-m", "scout_host", "run", "line_traj", "--port",
                          sim_pty.port, "--out", str(tmp_path / "run"), "--no-plots"],
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # reset once the run is under way: the host has spoken and its START has been taken
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not started(tmp_path / "run" / "events.log"):
            time.sleep(0.05)
        assert started(tmp_path / "run" / "events.log"), "the run never started"
        sim_pty.sim.schedule_reset(int((sim_pty.time + 0.5) * 16e6), "watchdog")
        out, _ = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
    s = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert p.returncode == 1, out
    assert s["outcome"] == "firmware_reset", s["message"]
    assert s["message"].startswith("the firmware reset during the run (boot clock went from")
    assert sim_pty.sim.resets and sim_pty.sim.resets[0][1] == 1


def started(events):
    return events.exists() and "main: uploaded" in events.read_text()
