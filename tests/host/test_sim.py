"""The host against the real firmware on the simulated Mega, through the simulator's pty: a full
run, Ctrl-C mid-run, a link that dies, parameters, the monitor (and, in `make bench`, a
calibration that must find the plant's own potentiometer and servo values)."""
import json
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavutil

from hosttest import REPO, main, spawn
from scout_host.link import dialect
from scout_host.record import load_csv


def read_tlog(path):
    dialect.load()
    c = mavutil.mavlink_connection(str(path), dialect="scout")
    out = []
    while (m := c.recv_msg()) is not None:
        out.append(m)
    return out


class Output:
    """A child's output, read by a thread (so the pipe never fills)."""

    def __init__(self, proc):
        import threading
        self.lines = []
        self.t = threading.Thread(target=self._read, args=(proc,), daemon=True)
        self.t.start()

    def _read(self, proc):
        for line in proc.stdout:
            self.lines.append(line)

    def text(self) -> str:
        return "".join(self.lines)

    def wait_for(self, text, timeout=60.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if text in self.text():
                return
            time.sleep(0.05)
        raise AssertionError(f"{text!r} not seen within {timeout} s; output:\n{self.text()}")

    def finish(self, timeout=60.0) -> str:
        self.t.join(timeout)
        return self.text()


def alive(pid) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[1].split()[0] != "Z"
    except OSError:
        return False


def children(pid):
    try:
        return [int(x) for x in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_full_run_on_the_simulator(sim_built, tmp_path, capsys):
    out = tmp_path / "run"
    # 35 mm. Measured (scout-host run line_traj --arms both, after the fixes below): 15.6..18.2
    # mm in 5 runs at load ~4 on 2 cores; with 2..3 more CPU hogs (load 6..10) a second mode of
    # 28.5..31.5 mm (one arm, at t ~ 1.85 s) in 3 of 8 runs. The simulation is a function of
    # its inputs; the one input timed by the wall clock is the host's bytes (heartbeats every
    # 250 ms wall = fewer ms simulated when the machine is busy), so the firmware's response
    # differs; a real tracking failure is > 100 mm. Peaks of 28..32 mm at ordinary load
    # came from the simulator's start-up: it ran in a thread of the host, starved of the
    # interpreter lock while the host planned (~0.5x real time), so the host met a firmware
    # just booted with arms still settling; now it runs in its own process, booted and settled
    # for 1 simulated s before the port is handed out (scout_hil.start process=True, boot_s).
    code, stdout, err = main("run", "line_traj", "--arms", "both", "--out", out,
                             "--tolerance-mm", "35", capsys=capsys)
    assert code == 0, stdout + err
    assert "outcome: SUCCESS" in stdout and f"run folder: {out}" in stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "success" and s["points"] == 20
    for arm in ("left", "right"):
        assert 0 < s["peak_error_mm"][arm] < 35 and s["final_error_mm"][arm] < 15
    assert s["telemetry_rows_main"] >= 60           # 3 s at 20 Hz, then the settling tail
    assert s["link"]["invalid_frames"] == 0 and s["overruns"] is not None
    assert s["firmware"]["params"]["CTRL_PERIOD_MS"] == 5 and len(s["firmware"]["params"]) >= 69  # 200 Hz
    # the .tlog: both directions, readable by pymavlink; the firmware accepted exactly our items
    msgs = read_tlog(out / "run.tlog")
    types = [m.get_type() for m in msgs]
    acks = [m for m in msgs if m.get_type() == "SCOUT_TRAJ_ACK"]
    assert len(acks) == 2 and all(a.result == 0 for a in acks)
    assert acks[-1].seq == 20 and f"{acks[-1].crc:#06x}" == s["upload"]["crc"]
    assert types.count("SCOUT_TRAJ_ITEM") >= 20 and "SCOUT_COMMAND" in types
    host_hb = [m for m in msgs if m.get_type() == "HEARTBEAT" and m.get_srcSystem() == 255]
    span = host_hb[-1]._timestamp - host_hb[0]._timestamp
    assert len(host_hb) / span > 5                  # PROTOCOL.md 3: at least every 250 ms
    d = load_csv(out / "telemetry.csv")
    assert types.count("SCOUT_TELEMETRY") == len(d["phase"])
    main_rows = d["phase"] == "main"
    # the recorded end-effector error is the model's fk against the trajectory
    assert np.nanmax(d["err_left_mm"][main_rows]) == pytest.approx(s["peak_error_mm"]["left"])
    assert (out / "telemetry.npz").exists()
    for png in ("joints_left", "joints_right", "ee_error", "ee_paths_3d", "torques_speeds"):
        assert (out / "plots" / f"{png}.png").stat().st_size > 10000
    # `plot` regenerates them from the folder alone
    for p in (out / "plots").iterdir():
        p.unlink()
    code, stdout, err = main("plot", out, capsys=capsys)
    assert code == 0 and (out / "plots" / "ee_error.png").exists()


def test_ctrl_c_mid_run_stops_then_holds(sim_built, tmp_path):
    out = tmp_path / "run"
    p = spawn("run", "line_traj", "--out", out, "--no-plots")
    o = Output(p)
    try:
        o.wait_for("running line_traj")
        bridges = children(p.pid)                        # the simulated Mega (scout-bridge)
        time.sleep(1.0)                                  # into the motion
        p.send_signal(signal.SIGINT)
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    text = o.finish()
    assert p.returncode == 130, text
    assert "Traceback" not in text
    assert "outcome: INTERRUPTED" in text and "STOP accepted, HOLD accepted" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "interrupted"
    msgs = read_tlog(out / "run.tlog")
    acks = [m for m in msgs if m.get_type() == "SCOUT_COMMAND_ACK"]
    assert [a.command for a in acks[-2:]] == [2, 3] and all(a.result == 0 for a in acks[-2:])
    assert acks[-2].state == 2                           # STOP -> IDLE, servos holding
    d = load_csv(out / "telemetry.csv")
    t_main = d["traj_time_ms"][d["phase"] == "main"]
    assert 0 < t_main.max() < 3000                       # it stopped before the end
    time.sleep(0.5)
    assert bridges and not any(alive(b) for b in bridges)   # the simulator is gone too


def test_a_link_that_dies_mid_run(sim_built, tmp_path):
    out = tmp_path / "run"
    p = spawn("run", "line_traj", "--out", out, "--no-plots")
    o = Output(p)
    try:
        o.wait_for("running line_traj")
        time.sleep(0.8)
        bridges = children(p.pid)
        assert bridges, "no simulator bridge process"
        for pid in bridges:                      # the simulated Mega dies: its pty goes away,
            os.kill(pid, signal.SIGKILL)         # as when a USB cable is pulled
        p.wait(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    text = o.finish()
    assert p.returncode == 3, text
    assert "Traceback" not in text and "outcome: LINK_LOST - link lost at t = " in text
    assert "device disconnected" in text
    s = json.loads((out / "summary.json").read_text())
    assert s["outcome"] == "link_lost"
    msgs = read_tlog(out / "run.tlog")                   # valid up to the last frame
    d = load_csv(out / "telemetry.csv")
    assert sum(m.get_type() == "SCOUT_TELEMETRY" for m in msgs) == len(d["phase"])
    assert (d["phase"] == "main").sum() >= 5


def test_params_get_set_and_a_refused_value(sim_built, capsys):
    code, out, err = main("params", "get", "CTRL_PERIOD_MS", "L?_POT_*", capsys=capsys)
    assert code == 0, err
    lines = out.strip().splitlines()
    assert lines[0].split() == ["CTRL_PERIOD_MS", "5"] and len(lines) == 1 + 6
    code, out, err = main("params", "set", "TELEM_RATE_HZ", "10", "HB_TIMEOUT_MS", "99999",
                          capsys=capsys)
    assert code == 2
    assert "TELEM_RATE_HZ    20 -> 10" in out
    assert "refused HB_TIMEOUT_MS = 99999 and kept 500" in err


def test_monitor_shows_live_telemetry(sim_built, capsys):
    code, out, err = main("monitor", "--seconds", "3", capsys=capsys)
    assert code == 0, err
    assert "state IDLE" in out and "L1" in out and "host link:" in out


@pytest.mark.bench
def test_calibration_recovers_the_plants_values(sim_built, tmp_path, capsys, scout3):
    """The simulated plant's potentiometers and servos differ from the description; the
    calibration must find them within 10 %, the damping of joints 2 and 3 too (--damping)."""
    from scout_hil.servo import ServoParams
    from scout_host.simulator import Simulator
    cfg = {"pot_errors": {"0,0": {"gain_error": 0.05, "offset_error_v": 0.04},
                          "0,1": {"gain_error": -0.04, "offset_error_v": -0.06},
                          "0,2": {"gain_error": 0.03, "offset_error_v": 0.05},
                          "1,0": {"gain_error": -0.05, "offset_error_v": -0.03},
                          "1,1": {"gain_error": 0.06, "offset_error_v": 0.02},
                          "1,2": {"gain_error": -0.03, "offset_error_v": -0.05}},
           "stiffness_scale": 0.75, "damping_scale": 1.3}
    pot_errors = {tuple(int(x) for x in k.split(",")): v for k, v in cfg["pot_errors"].items()}
    sim = Simulator(elf=sim_built, pot_errors=pot_errors, stiffness_scale=cfg["stiffness_scale"],
                    damping_scale=cfg["damping_scale"])
    pty = sim.start()
    try:
        # the simulator is not this command's own: allow for a busy machine slowing it down
        code, out, err = main("calibrate", "--port", pty, "--out", tmp_path / "cal", "--hold", "0.7",
                              "--link-timeout", "10", "--damping", capsys=capsys)
        assert code == 0, out + err
        code, out2, err = main("params", "get", "*_POT_GAIN", "R3_K_SERVO", "--port", pty,
                               capsys=capsys)
    finally:
        sim.stop()
    import tomllib
    cal = tomllib.loads((tmp_path / "cal" / "calibration.toml").read_text())
    written = dict(line.split() for line in out2.strip().splitlines())
    for c, ch in enumerate(("L1", "L2", "L3", "R1", "R2", "R3")):
        a, j = divmod(c, 3)
        e = cfg["pot_errors"][f"{a},{j}"]
        pot = scout3.joints[j].pot
        gain, offs = pot.gain * (1 + e["gain_error"]), pot.offset + e["offset_error_v"]
        k = ServoParams.from_joint(scout3.joints[j], "study", stiffness_scale=0.75).stiffness
        r = cal[ch]
        assert r["pot_gain"] == pytest.approx(gain, rel=0.10), ch
        assert abs(r["pot_gain"] / gain - 1) < 0.03, ch              # in fact within 3 %
        assert r["pot_offset"] == pytest.approx(offs, rel=0.10), ch
        assert abs(r["pot_offset"] - offs) < 0.015, ch               # within 15 mV
        if j == 0:
            assert r["k_servo_observable"] is False                   # vertical axis
            assert r["damping_observable"] is False
        else:
            assert r["k_servo"] == pytest.approx(k, rel=0.10), ch
            # the plant's motor damping at full drive (stall / w_nl x 1.3) + the joint's viscous
            p = ServoParams.from_joint(scout3.joints[j], "study", damping_scale=cfg["damping_scale"])
            fr = scout3.joints[j].friction
            assert r["damping"] == pytest.approx(p.motor_damping + fr.viscous, rel=0.10), ch
            assert r["stall_minus_coulomb"] == pytest.approx(p.stall_torque - fr.coulomb, rel=0.10), ch
        assert float(written[f"{ch}_POT_GAIN"]) == pytest.approx(r["pot_gain"], rel=1e-6)
    assert float(written["R3_K_SERVO"]) == pytest.approx(cal["R3"]["k_servo"], rel=1e-6)


def test_soft_limits_of_the_firmware_refuse_before_anything_moves(sim_built, tmp_path, capsys):
    """The host's plan checks use the description; the firmware has its own soft limits (its
    parameters). Lowered on the firmware, they refuse the run before any motion, naming the
    waypoint and joint; sent anyway, the firmware's upload check refuses it too."""
    from scout_model import load_robot
    from scout_model.trajectory import load_trajectory
    from scout_host.link import Link, UploadRejected, upload
    from scout_host.plan import encode, make_plan
    from scout_host.simulator import Simulator
    sim = Simulator(elf=sim_built)
    pty = sim.start()
    try:
        code, out, err = main("params", "set", "L3_Q_MAX", "2.0", "--port", pty, capsys=capsys)
        assert code == 0, err
        code, out, err = main("run", "line_traj", "--port", pty, "--out", tmp_path / "run",
                              "--no-plots", capsys=capsys)
        assert code == 2, out + err
        import re
        assert re.search(r"trajectory refused, nothing moved: the trajectory: waypoint 0 "
                         r"\(t = 0.000 s\): joint L3 = 2.3529 rad is outside the firmware's soft "
                         r"limits L3_Q_MIN = 0, L3_Q_MAX = 2 rad", out), out
        msgs = read_tlog(tmp_path / "run" / "run.tlog")
        assert not any(m.get_type() in ("SCOUT_TRAJ_COUNT", "SCOUT_COMMAND") for m in msgs)
        # the firmware's own check, on an upload made directly
        link = Link(pty)
        try:
            link.connect(5)
            plan = make_plan(load_robot("scout3"), load_trajectory("line_traj"))
            with pytest.raises(UploadRejected, match=r"the firmware rejected waypoint 0: joint L3 "
                                                      r"is outside its soft limits"):
                upload(link, encode(plan))
        finally:
            link.close()
    finally:
        sim.stop()
