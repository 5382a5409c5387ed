"""The live view (`--live`): its ring is bounded, its producer never waits for the drawer, and
what it holds is what the run folder recorded, checked against the run's .tlog decoded by
pymavlink and its telemetry.csv read with the csv module; without a display the run goes on
without it. Drawing happens on matplotlib's Agg backend (MPLBACKEND=Agg)."""
import csv
import json
import os
import struct
import subprocess
import sys
import tomllib

import numpy as np
import pytest
from pymavlink import mavutil

from hosttest import REPO
from scout_host import live
from scout_host.link import dialect

ARMS = ["left", "right"]
CHANNELS = ["L1", "L2", "L3", "R1", "R2", "R3"]
UNITS = tomllib.loads((REPO / "firmware" / "dialect" / "contract.toml").read_text())["units"]


def cli(*args, env: dict, timeout: float):
    """`scout-host ARGS` in a fresh interpreter without a display, plus `env`."""
    e = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY",
                                                          "MPLBACKEND")}
    e.update(PYTHONUNBUFFERED="1", **env)
    return subprocess.run([sys.executable, "-m", "scout_host", *map(str, args)],
                          capture_output=True, text=True, timeout=timeout, env=e)


def row(k: int) -> dict:
    """A telemetry row whose every value encodes k and its column (to catch any shuffle)."""
    r = {"host_time_s": 0.05 * k, "traj_time_ms": 50.0 * k, "phase": "main"}
    for g, (c0, scale) in {"q": (1, 1e-3), "q_des": (2, 1e-3), "u": (3, 1e-2),
                           "speed": (4, 1.0)}.items():
        for j, c in enumerate(CHANNELS):
            r[f"{g}_{c}"] = scale * (c0 * 1000 + 10 * j + k % 255)
    r["err_left_mm"], r["err_right_mm"] = 0.5 * k, float("nan")
    return r


def as_record(k: int) -> list:
    """Row k in the order the live view's records are documented to hold (live.fields)."""
    r = row(k)
    vals = [r["host_time_s"], r["traj_time_ms"], 2.0]          # phase "main" is code 2
    for g in ("q", "q_des", "u", "speed"):
        vals += [r[f"{g}_{c}"] for c in CHANNELS]
    return [float(k)] + vals + [r["err_left_mm"], r["err_right_mm"]]


def without_sent_clock(a: np.ndarray) -> np.ndarray:
    return np.delete(a, 1, axis=1)                  # column 1: the producer's clock at sending


def test_the_ring_is_bounded_and_keeps_the_newest_records():
    n_fields = len(live.fields(ARMS))
    ring = live.LiveRing(ARMS, capacity=50)
    blob = b"".join(struct.pack(f"<{n_fields}d", k, 0.0, *as_record(k)[1:]) for k in range(173))
    for i in range(0, len(blob), 1000):              # reads that split records
        ring.feed(blob[i:i + 1000])
        assert ring.buf.shape == (50, n_fields) and len(ring) <= 50
    assert ring.total == 173 and len(ring) == 50 and ring.pending == b""
    ref = np.array([as_record(k) for k in range(123, 173)])
    np.testing.assert_array_equal(without_sent_clock(ring.array()), ref)
    assert list(ring.column("seq")) == list(range(123, 173))


def test_a_slow_drawer_never_blocks_the_producer():
    r, w = os.pipe()
    try:
        feed = live.LiveFeed(w, ARMS)
        ring = live.LiveRing(ARMS, capacity=100000)
        assert not os.get_blocking(w)
        accepted = []
        for k in range(6000):                        # ~1.5 MB: far more than a pipe holds
            if feed.push(row(k)):
                accepted.append(k)
            if k % 500 == 499:                       # the drawer takes 1 kB now and then
                ring.feed(os.read(r, 1000))
        assert feed.pushed == 6000 and feed.sent == len(accepted)
        assert feed.sent + feed.dropped == 6000 and feed.dropped > 0 and feed.sent > 0
        os.set_blocking(r, False)
        while True:
            try:
                chunk = os.read(r, 65536)
            except BlockingIOError:
                break
            ring.feed(chunk)
        # exactly the accepted samples arrived, whole and in order
        assert ring.pending == b"" and list(ring.column("seq").astype(int)) == accepted
        np.testing.assert_array_equal(without_sent_clock(ring.array()),
                                      np.array([as_record(k) for k in accepted]))
        os.close(r)
        r = None
        assert not feed.push(row(6000)) and feed.closed_by_reader   # the viewer is gone
        assert feed.dropped == 6001 - len(accepted)
    finally:
        os.close(w)
        if r is not None:
            os.close(r)


def test_the_figure_shows_what_the_ring_holds():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from scout_host.live_view import WINDOW_S, LiveFigure
    spec = {"arms": ARMS, "active": [True, False], "n": 3, "title": "test",
            "q_limits": [[-1.6, 1.6], [-3.2, 0.0], [0.0, 3.2]]}
    ring = live.LiveRing(ARMS, capacity=1000)
    ring.append(np.array([[r[0], 0.0, *r[1:]] for r in map(as_record, range(600))]))
    f = LiveFigure(plt, spec, ring.index)
    try:
        f.frame(ring.array(), "status")
        t = np.array([row(k)["host_time_s"] for k in range(600)])      # 30 s of samples
        assert f.xlim[1] >= t[-1] and f.xlim[1] - f.xlim[0] == pytest.approx(WINDOW_S)
        shown = t >= f.xlim[0]
        assert 0 < shown.sum() < 600
        # the panels of the run folder's figures: every arm's joints; the error, torques and
        # speeds of the arm that follows the trajectory (left)
        left = CHANNELS[:3]
        assert set(f.lines) == ({f"q_{c}" for c in CHANNELS} | {f"q_des_{c}" for c in CHANNELS}
                                | {"err_left_mm"} | {f"u_{c}" for c in left}
                                | {f"speed_{c}" for c in left})
        for name, line in f.lines.items():
            y = np.array([row(k)[name] for k in range(600)])[shown]
            np.testing.assert_array_equal(line.get_xdata(), t[shown])
            np.testing.assert_array_equal(line.get_ydata(), y)
            lo, hi = line.axes.get_ylim()                 # widened where the data left it
            assert lo <= y.min() and y.max() <= hi, name
    finally:
        plt.close(f.fig)


def test_row_from_telemetry_uses_the_contracts_units(dialect_built):
    m = dialect.load()
    msg = m.MAVLink_scout_telemetry_message(1000, 50, 8000, 3, 3, 1,
                                            [-6747, -24951, 23529, 1, 2, 3], [0] * 6, [7, 8, 9, 10, 11, 12], [100, -200, 0, 0, 0, 5],
                                            [3000] * 6, [3000] * 6, [255, 0, 1, 2, 3, 4])
    r = live.row_from_telemetry(msg, t0=0.0)
    assert r["q_L1"] == pytest.approx(-6747 / UNITS["q_per_rad"])
    assert r["q_des_R3"] == pytest.approx(12 / UNITS["q_per_rad"])
    assert r["u_L2"] == pytest.approx(-200 / UNITS["u_per_nm"])
    assert r["speed_L1"] == 255 and r["traj_time_ms"] == 50 and r["phase"] == "idle"


def test_a_viewer_that_cannot_open_a_window_is_reported_and_dropped(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("MPLBACKEND", "TkAgg")        # asked for a window where none can open
    view = live.LiveView(ARMS, [True, True], "test")
    view.proc.wait(timeout=60)
    for k in range(10):
        view.push(row(k))                            # into a closed pipe: dropped, no exception
    res = view.close()
    assert res["viewer"]["error"].startswith("no live view")
    assert res["producer"]["pushed"] == 10 and res["producer"]["dropped"] == 10


def read_tlog_telemetry(path):
    dialect.load()
    c = mavutil.mavlink_connection(str(path), dialect="scout")
    out = []
    while (x := c.recv_msg()) is not None:
        if x.get_type() == "SCOUT_TELEMETRY":
            out.append(x)
    return out


def test_the_live_view_holds_what_the_run_folder_recorded(sim_built, tmp_path):
    out = tmp_path / "run"
    p = cli("run", "line_traj", "--arms", "both", "--live", "--out", out, "--tolerance-mm", "35",
            env={"MPLBACKEND": "Agg"}, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert "live view (Agg): " in p.stdout and "Traceback" not in p.stderr
    tel = read_tlog_telemetry(out / "run.tlog")
    with open(out / "telemetry.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == len(tel) > 60
    held = np.load(out / "live_view.npz")
    seq = held["seq"].astype(int)
    assert len(seq) > 60 and np.all(np.diff(seq) > 0) and seq[-1] < len(tel)
    s = json.loads((out / "summary.json").read_text())["live_view"]
    assert s["producer"]["pushed"] == len(tel)       # every telemetry frame went to the view
    assert s["producer"]["sent"] + s["producer"]["dropped"] == len(tel)
    assert s["viewer"]["received"] == s["producer"]["sent"] == len(seq)
    assert s["viewer"]["frames"] >= 1
    qs, us = UNITS["q_per_rad"], UNITS["u_per_nm"]
    for i, k in enumerate(seq):                      # each held sample is that frame, decoded
        m, r = tel[k], rows[k]
        for j, c in enumerate(CHANNELS):
            assert held[f"q_{c}"][i] == pytest.approx(m.q[j] / qs, abs=1e-12)
            assert held[f"q_des_{c}"][i] == pytest.approx(m.q_des[j] / qs, abs=1e-12)
            assert held[f"u_{c}"][i] == pytest.approx(m.u[j] / us, abs=1e-12)
            assert held[f"speed_{c}"][i] == m.speed[j]
        assert held["traj_time_ms"][i] == m.traj_time_ms
        assert held["phase"][i] == ["idle", "approach", "main"].index(r["phase"])
        assert held["host_time_s"][i] == pytest.approx(float(r["host_time_s"]), abs=1e-4)
        for a in ARMS:                               # the error, as the recording has it
            ref = float(r[f"err_{a}_mm"])
            got = held[f"err_{a}_mm"][i]
            assert (np.isnan(got) and np.isnan(ref)) or got == pytest.approx(ref, rel=1e-5)
    assert np.isfinite(held["err_left_mm"]).sum() > 40
    for png in ("joints_left", "joints_right", "ee_error", "ee_paths_3d", "torques_speeds",
                "live"):
        assert (out / "plots" / f"{png}.png").stat().st_size > 10000


def test_live_without_a_display_runs_without_the_view(sim_built, tmp_path):
    out = tmp_path / "run"
    p = cli("run", "line_traj", "--arms", "left", "--live", "--out", out, "--tolerance-mm", "35",
            env={}, timeout=300)
    assert p.returncode == 0, p.stdout + p.stderr
    assert ("--live: no display (DISPLAY and WAYLAND_DISPLAY are not set): going on without the "
            f"live view; the figures are written to {out}/plots as always") in p.stderr
    assert "live view (" not in p.stdout
    assert "live_view" not in json.loads((out / "summary.json").read_text())
    assert not (out / "live_view.npz").exists() and not (out / "plots" / "live.png").exists()
    for png in ("joints_left", "joints_right", "ee_error", "ee_paths_3d", "torques_speeds"):
        assert (out / "plots" / f"{png}.png").stat().st_size > 10000


def test_monitor_live_draws_offscreen(sim_built):
    p = cli("monitor", "--seconds", "3", "--live", env={"MPLBACKEND": "Agg"}, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    line = next(x for x in p.stdout.splitlines() if x.startswith("live view (Agg): "))
    assert int(line.split(": ")[1].split()[0]) >= 1     # frames drawn
