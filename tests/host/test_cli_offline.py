"""The CLI without a robot: help, trajectories, a refused trajectory, ports that are not ours."""
import os
import subprocess
import sys
import threading
import time

import pytest
import serial

from hosttest import cli, main


@pytest.mark.parametrize("cmd", [["run"], ["traj"], ["traj", "list"], ["traj", "show"], ["plot"],
                                 ["params"], ["params", "get"], ["params", "set"], ["monitor"],
                                 ["flash"], ["calibrate"]])
def test_every_command_has_help_with_examples(cmd, capsys):
    code, out, err = main(*cmd, "--help", capsys=capsys)
    assert code == 0, err
    assert "examples:" in out and "scout-host " + cmd[0] in out


def test_traj_list_and_show(tmp_path, capsys):
    code, out, err = main("traj", "list", capsys=capsys)
    assert code == 0
    for name in ("line_traj", "circle", "min_jerk"):
        assert name in out
    png = tmp_path / "line.png"
    code, out, err = main("traj", "show", "line_traj", "--arms", "both", "--load", "0.3", "--plot",
                          png, capsys=capsys)
    assert code == 0, err
    assert "20 waypoints over 3 s" in out and "-0.6747" in out and png.stat().st_size > 10000
    assert "internal force peak" in out


def test_a_refused_trajectory_sends_and_writes_nothing(tmp_path):
    bad = tmp_path / "far.csv"
    bad.write_text("t,x,y,z\n0,0.1,0,0.15\n1,0.12,0,0.22\n2,0.6,0,0.2\n3,0.1,0,0.15\n")
    out = tmp_path / "run"
    r = cli("run", bad, "--out", out, cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.startswith("scout-host: error: trajectory refused, nothing sent: far: left arm: "
                               "waypoint 2 (t = 2.000 s): point")
    assert "Traceback" not in r.stderr and "simulator" not in r.stdout
    assert not out.exists() and not (tmp_path / "build").exists()


def test_a_file_with_times_going_backwards_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = tmp_path / "back.csv"
    bad.write_text("t,x,y,z\n0,0.1,0,0.15\n1,0.1,0,0.2\n0.5,0.1,0,0.25\n")
    code, out, err = main("run", bad, capsys=capsys)
    assert code == 2 and "line 4 (point 2): time 0.5 s is not after" in err
    assert not (tmp_path / "build").exists()


def test_a_missing_port(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, out, err = main("run", "line_traj", "--port", "/dev/ttyDOES_NOT_EXIST", capsys=capsys)
    assert code == 2
    assert "serial port /dev/ttyDOES_NOT_EXIST does not exist" in err
    assert not (tmp_path / "build").exists()


@pytest.fixture
def pty_pair():
    master, slave = os.openpty()
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


def test_a_busy_port(tmp_path, pty_pair, capsys):
    _, name = pty_pair
    holder = serial.Serial(name, exclusive=True)
    try:
        code, out, err = main("params", "get", "--port", name, capsys=capsys)
    finally:
        holder.close()
    assert code == 2 and f"serial port {name} is busy" in err


def _feeder(master, data, stop):
    while not stop.is_set():
        try:
            os.write(master, data)
        except OSError:
            return
        time.sleep(0.05)


@pytest.mark.parametrize("kind", ["silent", "garbage", "other_mavlink"])
def test_a_port_that_is_not_our_firmware(tmp_path, pty_pair, kind, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    master, name = pty_pair
    stop = threading.Event()
    if kind == "garbage":
        data = b"ready>\r\n\xfd\x09\x00\x00"
    elif kind == "other_mavlink":               # an ArduPilot-style vehicle: heartbeats only
        from pymavlink.dialects.v20 import common
        data = bytes(common.MAVLink_heartbeat_message(2, 3, 81, 0, 4, 3).pack(common.MAVLink(None, 1, 1)))
    else:
        data = None
    th = threading.Thread(target=_feeder, args=(master, data, stop), daemon=True) if data else None
    if th:
        th.start()
    try:
        code, out, err = main("run", "line_traj", "--port", name, "--connect-timeout", "1.5",
                              capsys=capsys)
    finally:
        stop.set()
    assert code == 2, err
    assert f"no Scout firmware on {name} within 1.5 s" in err
    why = {"silent": "nothing was received", "garbage": "no valid MAVLink frame",
           "other_mavlink": "HEARTBEATs from [(1, 1)] but no SCOUT_STATUS"}[kind]
    assert why in err
    assert not (tmp_path / "build").exists()          # nothing connected: no run folder left


def test_plot_of_a_folder_that_is_not_a_run(tmp_path, capsys):
    code, out, err = main("plot", tmp_path, capsys=capsys)
    assert code == 2 and "no telemetry.csv" in err


def test_flash_checks_the_port_first(capsys):
    code, out, err = main("flash", "--port", "/dev/ttyDOES_NOT_EXIST", capsys=capsys)
    assert code == 2 and "does not exist" in err
