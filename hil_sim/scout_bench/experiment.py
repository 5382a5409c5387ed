"""The study's experiment on the simulated robot, with the real firmware: line_traj as 20
waypoints in 3 s, uploaded over MAVLink, started, observed through telemetry; peak
end-effector errors, overload, load-carrying capacity by bisection.

The study's setup (experiment.md): the firmware's defaults (law every 50 ms, ACT_MODE 0 = the
study's speed map, waypoints handed off ahead of their time = WP_HANDOFF 0), no feed-forward
(the law knows nothing of the payload), the arms starting at rest in line_traj's start pose.
"One arm" = the left arm alone carrying a point mass at its end effector (the right arm is not
simulated; its waypoints hold its start pose); "both arms" = the two arms holding one object
through stiff spring-dampers (grasp.py), both following line_traj (the two end effectors meet
at the line's points).

Errors: `peak_err_meas` from the firmware's own telemetry (its measured angles through the
forward kinematics, against line_traj at the telemetry's trajectory time: what the study's
potentiometer records give); `peak_err_true` from the plant's angles every 1 ms. Both over the
motion, 0 <= t <= 3 s; `final_err` is the true error `settle` s after the end.

Capacity criterion (`success`): the motion completes (state DONE), the true peak error stays
below `fail_peak` (default 40 mm, twice the study's cooperative 20 mm) and the final error
below `fail_final` (20 mm). Past the capacity a servo stalls (demand beyond its motor line with
the joint not moving) and the arm sags or drops: errors jump from ~1..2 cm to many cm, so the
capacity hardly depends on the exact thresholds (the report shows the errors next to it).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
from scout_codegen.contract import contract

from scout_host.link import Link, Recorder, SerialPort, Waypoints, dialect, upload
from scout_host.link import params as link_params

from scout_hil.api import DEFAULT_ELF, start
from scout_model.payload import Payload
from scout_hil.line_traj import N_POINTS, line_traj, line_waypoints, robot_of, start_pose

DURATION = 3.0
FAIL_PEAK = 0.040
FAIL_FINAL = 0.020
STUDY_PEAK = {"one": 0.014, "both": 0.020}       # m, experiment.md
ACT_MODES = {k.lower(): v for k, v in contract().params_by_name()["ACT_MODE"].values}
# The study's control period (experiment.md: 20 Hz). The firmware's default is 5 ms (200 Hz):
# run_line sets this one explicitly so the study's experiment stays reproducible; a caller's
# params (e.g. {"CTRL_PERIOD_MS": 5}) override it.
STUDY_PERIOD_MS = 50
PTY_POLL_S = 0.002      # over the pty: the longest read of the run loop
STREAM_POLL_S = 0.05    # over the stream port: the longest wait for a frame
# The script's own timing is part of the experiment: its errors depend on the instant of START
# within the servos' 20 ms frame (by up to ~5 mm of peak error), and START comes when the
# upload is done. The script waits this long after the firmware is heard (the host's first
# heartbeat goes out meanwhile), then sets the parameters, uploads and starts.
CONNECT_PAUSE_S = 0.01

@dataclass
class Result:
    case: str
    payload: float
    ok: bool = False
    done: bool = False
    peak_err_meas: float = float("nan")
    peak_err_true: float = float("nan")
    final_err: float = float("nan")
    final_err_meas: float = float("nan")
    stalled: list = field(default_factory=list)     # servos stalled at the end (channel names)
    sat_fraction: float = 0.0                      # share of motion ticks with a servo on its line
    speed_sat_fraction: float = 0.0                # telemetry updates with speed 255 somewhere
    grasp_force_max: float = float("nan")          # N, |F_a| max over arms and time
    grasp_internal_max: float = float("nan")       # N, |(F_0 - F_1)/2| max
    grasp_drift_max: float = float("nan")          # m
    load_share: list = field(default_factory=list)  # per arm, mean vertical share of the weight
    telemetry_bytes: bytes = b""
    uart_out: bytes = b""
    uart_in: bytes = b""
    cycles_max: int = 0
    overruns: int = 0
    sim_s: float = 0.0
    wall_s: float = 0.0
    events: dict = field(default_factory=dict)
    tel: dict = field(default_factory=dict)
    rec: dict = field(default_factory=dict)
    link: object = None                            # the scout_host Link it ran over
    log: object = None                             # its Recorder (telemetry, statuses, ...)
    bridge_log: str = ""                           # the bridge's stderr (its --stats with stats=True)

    def summary(self) -> dict:
        d = {k: getattr(self, k) for k in ("case", "payload", "ok", "done", "peak_err_meas",
                                          "peak_err_true", "final_err", "final_err_meas", "stalled",
                                          "sat_fraction", "speed_sat_fraction", "grasp_force_max",
                                          "grasp_internal_max", "grasp_drift_max", "load_share",
                                          "cycles_max", "overruns", "sim_s", "wall_s")}
        for k, v in d.items():
            if isinstance(v, float):
                d[k] = None if not np.isfinite(v) else round(v, 6)
        return d


def _ee(robot, arm_i, q3) -> np.ndarray:
    a = robot.arms[arm_i]
    return np.asarray(a.base) + robot.fk(q3)[:3, 3]


def run_line(elf=None, *, case: str = "one", payload: float = 0.09, servo_set: str = "study",
             act_mode: str = "speed", params=None, seed: int = 1, settle: float = 1.0,
             stiffness_scale: float = 1.0, damping_scale: float = 1.0, flexible: bool = False,
             stop_heartbeats_at: float | None = None, reset_at: float | None = None,
             reset_kind: str = "watchdog", reset_phase_us: int = 5000, after_start=None, fail_peak: float = FAIL_PEAK,
             fail_final: float = FAIL_FINAL, keep: bool = True, uart: str = "stream",
             pace: float | None = None, clock: str = "sim", on_reply=None, on_connect=None,
             **sim_kw) -> Result:
    """One line_traj run (case "one": left arm alone, payload at its end effector; "both": both
    arms holding one object of mass `payload`). stop_heartbeats_at / reset_at: seconds after
    START (link loss; a reset of kind `reset_kind` at that instant). The host is scout_host's
    Link, over the stream port on simulated time, or with uart="pty" over the pseudo-terminal
    (the simulator in its thread) with clock="sim" (its timeouts and heartbeats on simulated
    time, any pace; default flat out) or clock="wall" (a real host's wall clock; pace default 1).
    on_connect(link): called once the firmware answered, before the parameters are set (e.g. to
    provision a signing key); after_start(link, seconds since START): every pass of the run loop."""
    elf = elf or DEFAULT_ELF
    robot = robot_of("scout3_flex" if flexible else "scout3")
    arms = ("left",) if case == "one" else "both"
    q0 = start_pose(robot_of())
    m = dialect.load()
    items = line_waypoints(robot_of(), active=(True, case != "one"))
    wall0 = time.perf_counter()
    if uart == "pty" and pace is None:
        pace = 1.0 if clock == "wall" else 0.0
    load = Payload.held_object(payload) if case == "both" else Payload.point_masses(payload)
    run = start(elf, robot=robot, arms=arms, payload=load, servo_set=servo_set, uart=uart,
                seed=seed, q0=q0, record=True, stiffness_scale=stiffness_scale,
                damping_scale=damping_scale, flexible=flexible, pace=pace, **sim_kw)
    res = Result(case, payload)
    sim = run.sim
    sim.on_reply = on_reply      # None: the plant runs in the bridge between firmware frames
    link = log = None
    try:
        if uart == "stream":
            port = run.stream
        else:
            port = SerialPort(run.port, clock=run.now if clock == "sim" else None)
        link = Link(port, nonce=0)        # a fixed first nonce: a seeded run repeats exactly
        log = Recorder(link)
        link.connect(3.0)
        link.pump(CONNECT_PAUSE_S)
        if on_connect:
            on_connect(link)
        want = {"CTRL_PERIOD_MS": STUDY_PERIOD_MS, "ACT_MODE": ACT_MODES[act_mode]}
        want.update(params or {})
        for name, value in want.items():
            link_params.set(link, name, value)
        upload(link, Waypoints(tuple(items)), traj_id=7)
        ack = link.command(m.SCOUT_CMD_START, traj_id=7)
        if ack.result != m.SCOUT_CMD_ACCEPTED:
            raise RuntimeError(f"START refused: result {ack.result}, state {ack.state}")
        t_start = link.now()
        res.events["start"] = sim.t
        end = t_start + DURATION + settle
        # on the stream port a poll waits until a frame comes (or the next heartbeat, or the
        # end): the simulation runs in RUNs between them. Per tick when something below must
        # be checked every tick.
        per_tick = stop_heartbeats_at is not None or reset_at is not None or after_start
        poll_s = (0.0 if per_tick else STREAM_POLL_S) if uart == "stream" else PTY_POLL_S
        while link.now() < end:
            now = link.now() - t_start
            if stop_heartbeats_at is not None and now >= stop_heartbeats_at and link.heartbeats:
                link.heartbeats = False
                res.events["heartbeats_stopped"] = sim.t
            if reset_at is not None and now >= reset_at and "reset" not in res.events:
                # at `reset_phase_us` after the next servo frame's start (timers 4 and 5 run in
                # phase: every pulse starts at the frame start and lasts at most 2.43 ms)
                rise = sim.last.servos[0].last_rise
                frame = 20000 * sim.bridge.f_cpu // 1000000
                c = rise + reset_phase_us * sim.bridge.f_cpu // 1000000
                first = (sim.k + 2) * sim.cycles
                while c < first:
                    c += frame
                sim.schedule_reset(c, reset_kind)
                res.events["reset"] = c / sim.bridge.f_cpu
            if after_start:
                after_start(link, now)
            link.poll(min(poll_s, end - link.now()))
        res.events["end"] = sim.t
    finally:
        res.sim_s = sim.t
        res.bridge_log = run.stop() or ""
        if uart != "stream" and link is not None:
            link.close()
        res.wall_s = time.perf_counter() - wall0
    res.events["resets"] = list(sim.resets)
    tel = log.telemetry
    res.telemetry_bytes = b"".join(t.raw for t in tel)
    if uart == "stream":
        res.uart_out = bytes(run.stream.rx_log)
        res.uart_in = bytes(run.stream.tx_log)
    res.link, res.log = link, log
    ta = telemetry_arrays(tel)
    res.tel = ta
    rec = sim.record.arrays()
    res.rec = rec
    force_log = _force_log(sim, rec)
    if log.statuses:
        res.cycles_max = int(log.statuses[-1].cycles_max)
        res.overruns = int(log.statuses[-1].overruns)
    _evaluate(res, sim, robot_of(), ta, rec, arms, force_log, fail_peak, fail_final, m)
    if not keep:
        res.rec, res.tel = {}, {}
    return res


def telemetry_arrays(tel) -> dict:
    """The telemetry fields (Recorder.telemetry) as arrays in SI units (rad, rad/s, N m, us)."""
    g = lambda f, s=1.0: np.array([getattr(t.msg, f) for t in tel], dtype=float) * s
    return {"t": np.array([t.t for t in tel]), "time_boot_ms": g("time_boot_ms"),
            "traj_time_ms": g("traj_time_ms"), "cycles": g("cycles"), "flags": g("flags"),
            "state": g("state"), "q": g("q", 1e-4), "qd": g("qd", 1e-3), "q_des": g("q_des", 1e-4),
            "u": g("u", 1e-3), "pulse_us": g("pulse", 0.5), "pulse_target_us": g("pulse_target", 0.5),
            "speed": g("speed")}


def _evaluate(res, sim, robot, ta, rec, arms, force_log, fail_peak, fail_final, m):
    tr = line_traj()
    n = robot.n
    act = sim.arm_idx
    st = ta["state"]
    running = np.isin(st, (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_DONE, m.SCOUT_STATE_HOLD))
    res.done = bool(np.any(st == m.SCOUT_STATE_DONE))
    # measured: telemetry q through FK against the line at the telemetry's trajectory time
    if running.any():
        errs = []
        tt = ta["traj_time_ms"][running] / 1000.0
        Q = ta["q"][running]
        moving = tt <= DURATION + 1e-9
        P = tr.position(np.clip(tt, 0, DURATION))
        for ai in act:
            E = np.array([_ee(robot, ai, q[ai * n:(ai + 1) * n]) for q in Q])
            errs.append(np.linalg.norm(E - P, axis=1))
        errs = np.max(errs, axis=0)
        res.peak_err_meas = float(errs[moving].max()) if moving.any() else float("nan")
        res.final_err_meas = float(errs[-1])
        res.speed_sat_fraction = float(np.mean([np.any(s == 255) for s in ta["speed"][running]]))
        # trajectory clock origin in simulated time: boot time + (time_boot - traj_time)
        i0 = np.flatnonzero(running)[0]
        t_boot = _boot_time(sim, ta["t"][i0], ta["time_boot_ms"][i0])
        t0 = t_boot + (ta["time_boot_ms"][i0] - ta["traj_time_ms"][i0]) / 1000.0
        res.events["traj_t0"] = t0
    else:
        t0 = res.events.get("start", 0.0)
    # true: plant angles every tick
    t = rec["t"]
    q = rec["q"]
    sel = (t >= t0) & (t <= t0 + DURATION)
    P = tr.position(np.clip(t - t0, 0, DURATION))
    err = np.zeros(len(t))
    for k, ai in enumerate(act):
        qa = q[:, k * n:(k + 1) * n]
        E = _ee_many(robot, ai, qa)
        err = np.maximum(err, np.linalg.norm(E - P, axis=1))
    res.peak_err_true = float(err[sel].max()) if sel.any() else float("nan")
    res.final_err = float(err[-1])
    res.rec["ee_err"] = err
    # servo on its motor line during the motion; stalled at the end (on the line, not moving)
    pl = sim.plant
    if not pl.flexible and sel.any():
        S = pl.servos.saturated_many(rec["pulse_us"][sel], rec["attached"][sel], q[sel], rec["qd"][sel])
        res.sat_fraction = float(np.mean(S.any(axis=1)))
        res.rec["saturated"] = S
    sat = pl.servos.saturated(pl.theta, pl.theta_d)
    names = [f"{'LR'[ai]}{j + 1}" for ai in act for j in range(n)]
    res.stalled = [names[i] for i in np.flatnonzero(sat & (np.abs(pl.theta_d) < 0.05))]
    if force_log:
        F = np.array([f for _, f, _ in force_log])
        D = np.array([d for _, _, d in force_log])
        tf = np.array([t for t, _, _ in force_log])
        m = (tf >= t0) & (tf <= t0 + DURATION)
        m = m if m.any() else slice(None)
        res.grasp_force_max = float(np.linalg.norm(F[m], axis=2).max())
        res.grasp_internal_max = float(np.linalg.norm(0.5 * (F[m][:, 0] - F[m][:, 1]), axis=1).max())
        res.grasp_drift_max = float(D[m].max())
        fz = F[m][:, :, 2]
        tot = fz.sum(axis=1, keepdims=True)
        if res.payload > 0 and np.all(np.abs(tot) > 1e-9):
            res.load_share = [round(float(x), 4) for x in (fz / tot).mean(axis=0)]
        res.rec["grasp_t"], res.rec["grasp_F"], res.rec["grasp_drift"] = tf, F, D
    res.ok = bool(res.done and res.peak_err_true < fail_peak and res.final_err < fail_final)


def _force_log(sim, rec) -> list:
    """(t, F, drift) of the grasp every 5th tick, from the recorded plant states."""
    if sim.grasp is None:
        return []
    out = []
    for i in range(4, len(rec["t"]), 5):           # tick k = i + 1, k % 5 == 0
        out.append((rec["t"][i], *sim.grasp.forces_and_drift_at(sim.plant, rec["q"][i],
                                                                 rec["qd"][i], rec["xo"][i])))
    return out


def _boot_time(sim, t_rx, time_boot_ms) -> float:
    """Simulated time of the firmware's last boot before an event seen at t_rx."""
    boots = [0.0] + [c / sim.bridge.f_cpu for c, _, _ in sim.resets]
    before = [b for b in boots if b <= t_rx]
    return before[-1] if before else 0.0


_FK_CACHE = {}


def _ee_many(robot, ai, Q) -> np.ndarray:
    from scout_hil.kin import Kinematics
    key = (robot.name, ai)
    if key not in _FK_CACHE:
        _FK_CACHE[key] = Kinematics(robot, [robot.arms[ai].base])
    k = _FK_CACHE[key]
    out = np.empty((len(Q), 3))
    for i, q in enumerate(Q):
        k.q[0] = q
        k.update()
        out[i] = k.p[0]
    return out


def capacity(elf=None, *, case: str = "one", start: float | None = None, tol: float = 0.005,
             max_runs: int = 16, limit: float = 5.0, **kw) -> dict:
    """Largest payload (kg) that `success` holds for, by bisection between a passing and a failing
    payload: from `start` (default the study's 0.09 / 0.3 kg) doubling up while it passes, or
    down to 0 when it fails. Every trial is a full run_line() (its summary kept in "runs")."""
    runs = []

    def trial(m):
        r = run_line(elf, case=case, payload=round(m, 6), keep=False, **kw)
        runs.append(r.summary())
        return r.ok

    m = start if start is not None else (0.09 if case == "one" else 0.3)
    if trial(m):
        lo, hi = m, 2 * m
        while trial(hi):
            lo, hi = hi, 2 * hi
            if hi > limit:
                return {"case": case, "capacity": None, "note": f"no failure up to {lo} kg",
                        "tol": tol, "runs": runs}
    else:
        lo, hi = 0.0, m
        if not trial(0.0):
            return {"case": case, "capacity": 0.0, "note": "fails without payload", "tol": tol,
                    "runs": runs}
    while hi - lo > tol and len(runs) < max_runs:
        mid = 0.5 * (lo + hi)
        if trial(mid):
            lo = mid
        else:
            hi = mid
    return {"case": case, "capacity": round(lo, 4), "first_failure": round(hi, 4), "tol": tol,
            "runs": runs}
