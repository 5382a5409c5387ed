"""A streamed trajectory on the simulated robot: a CSV of timed points planned by scout-host's
planner, streamed by scout-host's link (link/stream.py) into the real firmware on simavr over
the in-process UART stream (simulated time, flat out), recorded, and measured against the CSV
itself (the plant's end effector at each row's trajectory time).

`loop_csv` writes the points of a slow loop in front of the robot that starts at line_traj's
start point (both arms reach it); the CI check streams 601 of them over 60 s, `make bench` 6 000
over 10 minutes (scout_bench.streaming).
"""
from __future__ import annotations

import subprocess
import time
from pathlib import Path

import numpy as np

from scout_hil.api import DEFAULT_ELF, start
from scout_hil.line_traj import line_traj, robot_of
from scout_host.link import Link, Recorder
from scout_host.link.stream import PointCheck, Streamer, points_of
from scout_host.plan import encode, make_plan, speed_capacity

from .experiment import _boot_time, _ee_many

REPO = Path(__file__).resolve().parents[2]

BAUD = 115200
LOOP_RADIUS = (0.03, 0.02)       # m: x, z half-widths of the loop
LOOP_PERIOD_S = 20.0
SETTLE_S = 0.5


def build_firmware() -> Path:
    """The product firmware (psa1g40q, 200 Hz) in a build folder of the benches' own."""
    out = REPO / "build" / "bench" / "fw-stream"
    subprocess.run(["make", "-s", "firmware", "LAW=psa1g40q", f"BUILD={out}"], cwd=REPO, check=True,
                   capture_output=True)
    return out


def loop_csv(path, duration: float, points: int) -> Path:
    """`points` rows t,x,y,z over `duration` s: a loop in the x-z plane through line_traj's
    start point, period LOOP_PERIOD_S, at rest at both ends (a smoothstep in and out)."""
    p0 = line_traj().position([0.0])[0]
    t = np.linspace(0.0, duration, points)
    ramp = np.clip(t / 2.0, 0, 1) * np.clip((duration - t) / 2.0, 0, 1)
    ph = 2 * np.pi * t / LOOP_PERIOD_S
    x = p0[0] + ramp * LOOP_RADIUS[0] * np.sin(ph)
    z = p0[2] + ramp * LOOP_RADIUS[1] * (1 - np.cos(ph))
    path = Path(path)
    with open(path, "w") as f:
        f.write("t,x,y,z\n")
        for k in range(points):
            f.write(f"{t[k]:.3f},{x[k]:.6f},{p0[1]:.6f},{z[k]:.6f}\n")
    return path


def provision(link, key: bytes, ts: int) -> None:
    """SETUP_SIGNING unsigned (no key yet), then the link signs all it sends."""
    m = link.mavlink
    link.heartbeats = False
    link.send(m.MAVLink_setup_signing_message(link.target.sysid, link.target.compid, list(key), ts))
    if not link.wait_for(lambda x: x.get_type() == "STATUSTEXT" and x.text == "Scout: signing key set",
                         1.0):
        raise RuntimeError("the firmware did not take the signing key")
    s = link.mav.signing
    s.secret_key, s.link_id, s.timestamp, s.sign_outgoing = key, 0, ts, True
    s.allow_unsigned_callback = lambda mav, msg_id: True
    link.signing = True
    link.heartbeats = True


def run_stream(csv_path, elf=None, *, arms: str = "both", sign_key: bytes | None = None,
               record: bool = True, bridge=None, settle: float = SETTLE_S) -> dict:
    """Plan, stream, run, measure. Returns a dict of figures and arrays."""
    from scout_model.trajectory import load_trajectory
    robot = robot_of()
    traj = load_trajectory(str(csv_path))
    wall0 = time.perf_counter()
    plan = make_plan(robot, traj, arms=arms, capacity=None)
    enc = encode(plan, hold_q=plan.q[0] if not all(plan.active) else None)
    plan_s = time.perf_counter() - wall0
    m_q0 = np.nan_to_num(plan.q[0])
    run = start(elf or DEFAULT_ELF, robot=robot, arms="both", uart="stream", q0=m_q0,
                record=record, bridge=bridge)
    sim = run.sim
    link = Link(run.stream, nonce=0)
    log = Recorder(link)
    res = {"points_file": int(plan.count), "plan_s": plan_s}
    try:
        fw = link.connect(3.0)
        link.pump(0.05)
        if sign_key is not None:
            provision(link, sign_key, 400_000_000_000)
        lo = [j.limits[0] for j in robot.joints] * len(robot.arms)
        hi = [j.limits[1] for j in robot.joints] * len(robot.arms)
        cap = np.tile(speed_capacity(robot), len(robot.arms))
        st = Streamer(link, points_of(enc), ff_scale=enc.ff_scale, stream_id=11,
                      check=PointCheck(lo, hi, cap))
        st.open()
        st.fill()
        res["prefilled"] = st.acked
        m = link.mavlink
        ack = link.command(m.SCOUT_CMD_START, traj_id=st.id)
        if ack.result != m.SCOUT_CMD_ACCEPTED:
            raise RuntimeError(f"START refused: result {ack.result}")
        t_start = st.stats.t_start = link.now()
        res["start_sim_s"] = sim.t
        done_at = None
        dry_seen = 0
        end_guard = t_start + plan.duration + 30.0
        while link.now() < end_guard:
            msgs = link.poll(0.0)
            st.service(msgs)
            for x in msgs:
                if x.get_type() != "SCOUT_TELEMETRY":
                    continue
                if x.flags & m.SCOUT_FLAG_STREAM_DRY:
                    dry_seen += 1
                if x.state == m.SCOUT_STATE_DONE and done_at is None:
                    done_at = link.now()
                if x.state in (m.SCOUT_STATE_HOLD, m.SCOUT_STATE_IDLE):
                    raise RuntimeError(f"the run ended in state {x.state} at {x.traj_time_ms} ms")
            if done_at is not None and link.now() - done_at >= settle:
                break
        run_s = link.now() - t_start
        link.pump(1.1)                         # the next SCOUT_STATUS
    finally:
        res["sim_s"] = sim.t
        res["bridge_log"] = run.stop() or ""
    res["wall_s"] = time.perf_counter() - wall0
    statuses = log.statuses
    s1 = statuses[-1]
    tel = log.telemetry
    ta = {k: np.array([getattr(t.msg, k) for t in tel], dtype=float)
          for k in ("time_boot_ms", "traj_time_ms", "state", "flags")}
    ta["t"] = np.array([t.t for t in tel])
    ss = st.stats.as_dict()
    res.update({"done": done_at is not None, "points_taken": st.acked, "run_s": run_s,
                "overruns": int(s1.overruns), "cycles_max": int(s1.cycles_max),
                "rx_overflow": int(s1.rx_overflow), "rx_bad": int(s1.rx_bad),
                "tx_dropped": int(s1.tx_dropped), "ram_static": int(s1.ram_static),
                "stack_free": int(s1.stack_free), "stream": ss, "dry_telemetry": dry_seen,
                "underruns": ss["underruns"], "depth": np.array(st.stats.depth),
                "link_share": ss["bytes_sent"] / (BAUD / 10.0 * max(run_s, 1e-9)),
                "telemetry": ta, "duration_s": plan.duration, "traj_end_ms": float(
                    ta["traj_time_ms"].max()) if len(tel) else 0.0})
    if record:
        res.update(_errors(sim, robot, plan, traj, ta, m))
    return res


def _errors(sim, robot, plan, traj, ta, m) -> dict:
    """The plant's end effector at each CSV row's trajectory time, against the row."""
    rows = np.loadtxt(traj.path, delimiter=",", skiprows=1)
    running = np.isin(ta["state"], (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_DONE))
    i0 = np.flatnonzero(running)[0]
    t_boot = _boot_time(sim, ta["t"][i0], ta["time_boot_ms"][i0])
    # trajectory time -> simulated time, from the telemetry (dry spells would stretch it)
    tt = ta["traj_time_ms"][running] / 1000.0
    ts = t_boot + ta["time_boot_ms"][running] / 1000.0
    keep = np.concatenate([[True], np.diff(tt) > 0])
    t_sim = np.interp(rows[:, 0], tt[keep], ts[keep])
    rec = sim.record.arrays()
    n = robot.n
    err = np.zeros(len(rows))
    for k, ai in enumerate(sim.arm_idx):
        if not plan.active[ai]:
            continue
        q = np.column_stack([np.interp(t_sim, rec["t"], rec["q"][:, k * n + j]) for j in range(n)])
        e = np.linalg.norm(_ee_many(robot, ai, q) - rows[:, 1:4], axis=1)
        err = np.maximum(err, e)
    return {"peak_err_mm": float(1e3 * err.max()), "rms_err_mm": float(1e3 * np.sqrt(np.mean(err ** 2))),
            "final_err_mm": float(1e3 * err[-1]), "rows": int(len(rows))}
