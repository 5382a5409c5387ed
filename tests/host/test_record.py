"""Records: the .tlog is pymavlink's format (read back by mavutil), the CSV survives a cut."""
import os
import struct

import numpy as np
import pytest
from pymavlink import mavutil

from scout_host.link import dialect
from scout_host.record import Recorder, Tlog, load_csv


def test_tlog_is_read_back_by_mavutil(tmp_path):
    m = dialect.load()
    mav = m.MAVLink(None, 1, 1)
    msgs = [m.MAVLink_heartbeat_message(m.MAV_TYPE_GENERIC, m.MAV_AUTOPILOT_GENERIC, 0, 2, 3, 3),
            m.MAVLink_scout_traj_count_message(1, 1, 77, 20, 0.001),
            m.MAVLink_scout_telemetry_message(1000, 50, 8000, 3, 3, 1, [1, 2, 3, 4, 5, 6],
                                              [0] * 6, [7] * 6, [100] * 6, [3000] * 6, [3000] * 6,
                                              [255] * 6)]
    log = Tlog(tmp_path / "run.tlog")
    for x in msgs:
        log.tap("tx", bytes(x.pack(mav)))
        mav.seq += 1
    log.close()
    raw = (tmp_path / "run.tlog").read_bytes()
    (t0,) = struct.unpack(">Q", raw[:8])          # 8-byte big-endian microseconds, then the frame
    assert abs(t0 / 1e6 - os.path.getmtime(tmp_path / "run.tlog")) < 60
    assert raw[8] == 0xFD                         # MAVLink 2 magic
    # with the Scout dialect every message decodes by name...
    c = mavutil.mavlink_connection(str(tmp_path / "run.tlog"), dialect="scout")
    got = []
    while (x := c.recv_msg()) is not None:
        got.append(x)
    assert [x.get_type() for x in got] == ["HEARTBEAT", "SCOUT_TRAJ_COUNT", "SCOUT_TELEMETRY"]
    assert got[1].traj_id == 77 and list(got[2].q) == [1, 2, 3, 4, 5, 6]
    assert abs(got[0]._timestamp - t0 / 1e6) < 1e-6
    # ...and a tool without it still reads the file (our ids as UNKNOWN_540xx)
    c = mavutil.mavlink_connection(str(tmp_path / "run.tlog"), dialect="common")
    types = []
    while (x := c.recv_msg()) is not None:
        types.append(x.get_type())
    assert types == ["HEARTBEAT", "UNKNOWN_54000", "UNKNOWN_54006"]


def test_csv_rows_are_flushed_and_a_cut_last_line_is_skipped(tmp_path, scout3):
    m = dialect.load()
    rec = Recorder(tmp_path, scout3)
    rec.set_phase("main", reference=lambda t: np.zeros((2, 3)), active=[True, False])
    tel = m.MAVLink_scout_telemetry_message(1000, 50, 8000, 3, 3, 1, [-6747, -24951, 23529, 0, -15000, 15000],
                                            [0] * 6, [0] * 6, [100] * 6, [3000] * 6, [3000] * 6, [255] * 6)
    rec.on_message(tel)
    # flushed already (nothing closed yet)
    d = load_csv(tmp_path / "telemetry.csv")
    assert len(d["phase"]) == 1 and d["phase"][0] == "main"
    import refmodel as ref
    q = np.array([-0.6747, -2.4951, 2.3529])
    ee = ref.fk(scout3.spec, q)[:3, 3] + np.array([0, 0.08, 0])
    np.testing.assert_allclose([d[f"ee_left_{x}"][0] for x in "xyz"], ee, atol=1e-5)
    assert d["err_left_mm"][0] == pytest.approx(np.linalg.norm(ee) * 1e3, rel=1e-5)
    assert np.isnan(d["err_right_mm"][0])                   # the right arm does not follow
    rec.close()
    with open(tmp_path / "telemetry.csv", "a") as f:        # a crash in the middle of a line
        f.write("12.5,main,1050,100")
    assert len(load_csv(tmp_path / "telemetry.csv")["phase"]) == 1
