"""Streaming on the host side, against independent references: scipy's clamped cubic spline
for a long points file, the limits and servo speeds written out here, the protocol's uint16
time range for the mode choice."""
import numpy as np
import pytest
from scipy.interpolate import CubicSpline

from scout_model.trajectory import EXACT_POINTS_MAX, load_trajectory
from scout_host.link.stream import PointCheck, StreamRefused
from scout_host.plan import PlanError, make_plan
from scout_host.stream_drive import choose_mode

P0 = (0.104635, 0.0, 0.150489)        # line_traj's start point: both arms reach it


def loop_rows(n, duration, r=0.02):
    t = np.linspace(0, duration, n)
    ph = 2 * np.pi * t / 20.0
    return np.column_stack([t, P0[0] + r * np.sin(ph), np.full(n, P0[1]), P0[2] + r * (1 - np.cos(ph))])


def write(tmp_path, rows, name="long.csv"):
    f = tmp_path / name
    f.write_text("t,x,y,z\n" + "\n".join(",".join(f"{v:.6f}" for v in r) for r in rows) + "\n")
    return f


def test_a_long_points_file_is_the_clamped_spline_through_its_points(tmp_path):
    rows = loop_rows(301, 30.0)
    assert len(rows) > EXACT_POINTS_MAX
    f = write(tmp_path, rows)
    tr = load_trajectory(f)
    rows = np.loadtxt(f, delimiter=",", skiprows=1)      # the numbers as written
    ref = CubicSpline(rows[:, 0], rows[:, 1:], bc_type="clamped")
    t = np.linspace(0, 30.0, 3001)
    for k, f in enumerate((tr.position, tr.velocity, tr.acceleration)):
        assert np.max(np.abs(f(t[:-1]) - ref(t[:-1], k))) < 1e-9
    assert np.allclose(tr.position([-1.0, 31.0]), rows[[0, -1], 1:])   # held before and after
    assert np.allclose(tr.velocity([31.0]), 0.0)


def test_a_streamed_plan_has_any_length_but_still_names_a_bad_point(scout3, tmp_path):
    rows = loop_rows(601, 60.0)
    plan = make_plan(scout3, load_trajectory(write(tmp_path, rows)), arms="both", capacity=None)
    assert plan.count == 601 and plan.duration == 60.0
    with pytest.raises(PlanError, match="firmware holds at most 64"):
        make_plan(scout3, load_trajectory(write(tmp_path, rows)), arms="both")
    bad = rows.copy()
    bad[400, 1] = 0.5                                  # out of reach, mid-stream
    with pytest.raises(PlanError, match=r"waypoint 400 \(t = 40\.000 s\)"):
        make_plan(scout3, load_trajectory(write(tmp_path, bad, "bad.csv")), arms="both",
                  capacity=None)


LO = [-1.5708, -3.1416, 0.0] * 2
HI = [1.5708, 0.0, 3.1416] * 2
SPEED = [5.0] * 6


def test_point_check_refuses_out_of_reach_and_too_fast_points_naming_them():
    chk = PointCheck(LO, HI, SPEED)
    q = [-6747, -24951, 23529, 6747, -24951, 23529]
    chk(0, (0, q, [0] * 6), None)
    far = list(q)
    far[2] = 31417 + 10                                # L3 past 3.1416 rad
    with pytest.raises(StreamRefused, match=r"point 7 \(t = 0\.700 s\): joint L3 .*out of reach"):
        chk(7, (700, far, [0] * 6), (600, q, [0] * 6))
    fast = list(q)
    fast[4] += 6000                                    # 0.6 rad in 0.1 s = 6 rad/s > 5
    with pytest.raises(StreamRefused, match=r"point 8 \(t = 0\.800 s\): joint R2 .* 6\.00 rad/s"):
        chk(8, (800, fast, [0] * 6), (700, q, [0] * 6))
    ok = list(q)
    ok[4] += 4000                                      # 4 rad/s: fine
    chk(9, (900, ok, [0] * 6), (800, q, [0] * 6))


def test_the_mode_follows_the_firmware_capacity_and_the_upload_time_range():
    assert choose_mode(20, 3000, 64) == "upload"
    assert choose_mode(64, 65535, 64) == "upload"
    assert choose_mode(65, 6000, 64) == "stream"
    assert choose_mode(30, 65536, 64) == "stream"      # SCOUT_TRAJ_ITEM.t_ms is uint16
