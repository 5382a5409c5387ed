"""Uploads through a fault-injecting link: scout-host's own link code (Link, upload) on a pty that
a FaultProxy relays to the simulator's UART with bytes dropped, corrupted, duplicated, reordered
and delayed at a set rate in both directions; the simulator paced to real time (the host's
timeouts are wall-clock).

Per error rate: the host connects on a clean link (at 5 % of bytes hit, a SCOUT_STATUS of
~80 bytes arrives whole 1.6 % of the time, so identification over such a link fails, saying
the link corrupts frames), then the faults start and `trials` uploads of line_traj there and
back (40 waypoints) follow; each either completes with the firmware's CRC equal to the host's
(every waypoint exactly right) or fails with the host's error text; then one run of the last
trajectory that did arrive, whose telemetry q_des is compared with the host's own interpolation
of the waypoints (what the firmware really follows), and whose telemetry loss (sequence gaps, invalid frames) the host counts. Wall-clock figures: noisy under
load (the load average is recorded beside them).
"""
from __future__ import annotations

import os
import time

import numpy as np

from .soak import q_des_reference

RATES = (0.0, 0.01, 0.05, 0.10)
TELEM_HZ = 20


def encoded_there_and_back():
    """line_traj's 20 waypoints and the same way back (40 waypoints, 6 s, ending where it starts,
    so that every rate's check run starts at the arms' pose) as the host's Encoded."""
    from scout_host.plan.planner import Encoded
    from .soak import line_cycle_items
    there, back = line_cycle_items()
    end = there[-1][0]
    items = there + [(end + 100 + t, q, ff) for t, q, ff in back]
    return items, Encoded(np.array([t for t, _, _ in items]), np.array([q for _, q, _ in items]),
                          np.array([ff for _, _, ff in items]), 0.0)


def trial_rate(sim_port: str, rate: float, trials: int, seed: int, run_s: float = 6.6) -> dict:
    from scout_bench.faultlink import FaultProxy, FaultSpec
    from scout_host.link import Link, LinkError, UploadRejected, upload
    items, enc = encoded_there_and_back()
    up, down = FaultSpec.uniform(rate, seed=seed), FaultSpec.uniform(rate, seed=seed + 1)
    row = {"rate": rate, "trials": trials, "ok": 0, "failed": [], "upload_s": [],
           "retries": [], "load_avg_1min": round(os.getloadavg()[0], 2)}
    proxy = FaultProxy(sim_port, FaultSpec(), FaultSpec())
    link = None
    try:
        link = Link(proxy.path)
        link.connect(10.0)                     # identified on a clean link, then the faults
        proxy.set_faults(up, down)
        last_ok = None
        for k in range(trials):
            try:
                res = upload(link, enc, traj_id=1000 + k)
            except (LinkError, UploadRejected) as e:
                row["failed"].append(str(e))
                continue
            row["ok"] += 1
            row["upload_s"].append(round(res.seconds, 3))
            row["retries"].append(res.retries)
            row.setdefault("restarts", []).append(res.restarts)
            last_ok = res.traj_id
        if last_ok is not None:
            row["run"] = run_check(link, items, last_ok, run_s)
        row["link"] = link.stats.as_dict()
    finally:
        if link is not None:
            link.close()
        proxy.close()
        row["faults"] = proxy.counts()
    return row


def run_check(link, items, traj_id: int, seconds: float) -> dict:
    """START the trajectory the firmware holds, compare its q_des with the waypoints sent."""
    from scout_host.link import LinkError
    m = link.mavlink
    out = {"started": False, "telemetry": 0, "q_des_err_max": None}
    lost0, bad0 = link.stats.lost_frames, link.stats.invalid_frames
    try:
        ack = link.command(m.SCOUT_CMD_START, traj_id)
    except LinkError as e:
        out["error"] = str(e)
        return out
    out["start_result"] = ack.result
    if ack.result != m.SCOUT_CMD_ACCEPTED:
        return out
    out["started"] = True
    err, n = 0.0, 0
    deadline = link.now() + seconds
    while link.now() < deadline:
        for msg in link.poll(0.05):
            if msg.get_type() != "SCOUT_TELEMETRY":
                continue
            n += 1
            if msg.state in (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_DONE):
                want = q_des_reference(items, np.array([msg.traj_time_ms], dtype=float))[0]
                err = max(err, float(np.max(np.abs(np.array(msg.q_des) - want))))
    try:
        link.command(m.SCOUT_CMD_STOP)
    except LinkError:
        pass
    out.update({"telemetry": n, "telemetry_expected": int(seconds * TELEM_HZ),
                "q_des_err_max": round(err, 3),
                "frames_lost": link.stats.lost_frames - lost0,
                "invalid_frames": link.stats.invalid_frames - bad0})
    return out


def run_flaky(rates=RATES, trials: int = 10, seed: int = 5, elf=None) -> dict:
    import scout_hil
    from scout_bench.experiment import robot_of, start_pose
    t0 = time.perf_counter()
    run = scout_hil.start(elf, uart="pty", pace=1.0, q0=start_pose(robot_of()), seed=seed)
    try:
        rows = [trial_rate(run.port, r, trials, seed + 10 * i) for i, r in enumerate(rates)]
        sim_s = run.time
    finally:
        run.stop()
    for r in rows:
        r["success_rate"] = round(r["ok"] / r["trials"], 3) if r["trials"] else None
        r["upload_s_median"] = round(float(np.median(r["upload_s"])), 3) if r["upload_s"] else None
        r["upload_s_max"] = max(r["upload_s"]) if r["upload_s"] else None
    return {"rows": rows, "sim_s": round(sim_s, 2), "wall_s": round(time.perf_counter() - t0, 1)}
