"""`scout-host calibrate`: potentiometer gain and offset per joint, servo stiffness from sag, and
(with --damping) servo damping from slews.

The reference is each servo's own pulse -> angle map (the firmware's PULSE_MIN/MAX, ANG_MIN/MAX):
the arms are driven slowly through a set of held poses, and at each pose, once every pulse has
reached its target, the potentiometer voltages and the pulses actually sent are averaged. A
held servo sags under gravity by e = g(q) / k + b sgn(g) (its loop's stiffness k and deadband
half-width b; static friction is negligible here), so per joint

    V = O + G (q_servo - g(q) / k - b sgn(g))

with q_servo from the pulse and g(q) the model's gravity torque (scout_codegen, with --load at
the end effector) is linear in O, G, G / k and G b: least squares, iterated with g evaluated at
the fitted angles. A joint whose gravity torque is identically zero (Scout's joint 1: its axis
is vertical) has no observable stiffness: it is reported so and its K_SERVO left unchanged.

Damping (--damping): a held pose shows none of it, so each joint gravity loads is slewed at full
servo speed, up and down through about a radian, with the other joints held. Once the pulse has
reached its target and the joint is still far behind it, the amplifier is at the supply and the
joint turns at the speed where the motor line meets the load:

    c w = s S - g(q),    c = Kt Ke / R + gear viscous,  S = stall - Coulomb,  s = sign(w)

(hil_sim/scout_hil/servo.py; quasi-static: the motor's mechanical time constant, 8..35 ms, is
below the telemetry's sampling). Integrated over stretches of the slew, c dq = s S dt -
integral(g dt): positions from the pots (a constant sampling delay shifts no difference), g from
the model at each measured pose; least squares in c and S over both directions (gravity makes
the joint slower up than down, which separates c from S). What that cannot show, said in the
results:
- joint 1 (vertical axis): no gravity torque, so a slew gives only S / c, its no-load speed;
- the split of c between the motor's back-EMF and the gears' viscous friction (both act on w);
- the damping inside the clip, i.e. the amplifier's drive style (coast: the duty times
  Kt Ke / R; brake: Kt Ke / R at any duty). It shows in the joint's lag behind a pulse ramp,
  (c / k) v, 10..25 ms of lag, but telemetry samples the pulse and the pots at 20..50 Hz at an
  unknown phase of the servo's 20 ms frame: up to 20 ms of timing, the size of the effect.

Results go to the firmware (<ch>_POT_GAIN, <ch>_POT_OFFS, <ch>_K_SERVO, verified and saved to
EEPROM by the firmware) and to calibration.toml in the output folder (the damping only there:
the firmware has no parameter for it), with the samples (poses.csv, slews.csv) and the
session's records (run.tlog, telemetry.csv).
"""
from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np

from scout_model.payload import Payload

from .errors import UserError
from .link.contract import CHANNELS, Q_UNIT

SETTLE_S = 0.3          # pulses at their targets this long before sampling
HOLD_S = 1.0            # averaging window per pose
MIN_G_NM = 0.02         # poses with |g| below this carry no stiffness information (deadband)
E_CLIP_RAD = 0.15       # joint this far behind its arrived pulse: amplifier at the supply (the
                        # description's full drive is at 40 us = 0.07 rad beyond a 0.004 rad band)
SLEW_TELEM_HZ = 50      # telemetry rate during the slews (restored after)
EXAMPLES = """examples:
  scout-host calibrate                               # on the simulator (recovers its plant)
  scout-host calibrate --port /dev/ttyACM0           # a real robot: measure and write params
  scout-host calibrate --port /dev/ttyACM0 --dry-run # measure only, write calibration.toml
  scout-host calibrate --port /dev/ttyACM0 --apply build/calibration/X/calibration.toml
  scout-host calibrate --damping                     # also slew joints 2, 3: their damping

The arms move slowly (a quarter of each servo's speed) through held poses above the table,
the left arm on the +y side and the right arm mirrored; keep the workspace clear and unloaded
(or give --load for a known mass at each end effector). With --damping, joints 2 and 3 of both
arms then swing at full servo speed, up and down through about a radian, above the table.
"""


def register(sub) -> None:
    from .session import add_link_args
    p = sub.add_parser("calibrate", help="potentiometer gain/offset and servo stiffness per joint",
                       description=__doc__, epilog=EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="scout3", help="robot description (default scout3)")
    p.add_argument("--out", metavar="DIR", help="output folder (default build/calibration/STAMP)")
    p.add_argument("--load", type=float, default=0.0, metavar="KG",
                   help="known mass at each end effector during calibration (default 0)")
    p.add_argument("--hold", type=float, default=HOLD_S, metavar="S",
                   help=f"averaging time per pose (default {HOLD_S:g} s)")
    p.add_argument("--dry-run", action="store_true", help="measure and fit, do not write parameters")
    p.add_argument("--damping", action="store_true",
                   help="also slew joints 2 and 3 at full servo speed to identify their damping "
                        "(calibration.toml only)")
    p.add_argument("--apply", metavar="TOML", help="write a saved calibration.toml's parameters "
                                                   "instead of measuring")
    add_link_args(p)
    p.set_defaults(fn=cmd_calibrate)


# ---- poses ------------------------------------------------------------------------------------

# (q2, q3) of the held poses: joint 2's gravity torque of both signs (link 2 leaning back or
# forward), joint 3's from nearly zero (link 3 upright) to its largest (link 3 level), with
# the end effector in front of the shoulder; ordered to keep the moves short.
POSE_GRID = [(-2.9, 1.6), (-2.6, 1.6), (-2.3, 1.0), (-2.9, 2.6), (-2.3, 2.2), (-1.8, 2.2),
             (-1.8, 1.6), (-1.8, 1.0), (-1.3, 1.0), (-1.3, 1.6)]
Q1_CHOICES = (0.3, -0.2, 0.1, 0.4, -0.1, 0.2, 0.0)


def _arm_pose_ok(robot, arm, qa, lo, hi) -> bool:
    """Above the table (z > 5 cm), at most 7 cm behind the shoulder, on the arm's own side."""
    p = robot.ee_position(qa)
    side = 1.0 if arm.base[1] >= 0 else -1.0
    return bool(np.all(qa >= lo) and np.all(qa <= hi) and p[2] > 0.05
                and p[0] * np.cos(qa[0]) + p[1] * np.sin(qa[0]) > -0.07
                and side * (arm.base[1] + p[1]) > 0.03)


def calibration_poses(robot) -> list[np.ndarray]:
    """Held poses (A, n) from POSE_GRID, joint 1 swept too, each kept only where both end
    effectors are above the table (z > 5 cm), at most 7 cm behind their shoulder and on their
    own side of the robot (|y| > 3 cm: the arms never meet). The right arm mirrors the left
    (q1 -> -q1). Singular poses are fine here: nothing is tracked in Cartesian space."""
    if robot.n != 3 or len(robot.arms) != 2:
        raise UserError(f"{robot.name}: calibration poses are defined for Scout (2 arms x 3 joints)")
    lo = np.array([j.limits[0] for j in robot.joints])
    hi = np.array([j.limits[1] for j in robot.joints])
    out = []
    for i, (q2, q3) in enumerate(POSE_GRID):
        for k in range(len(Q1_CHOICES)):
            q1 = Q1_CHOICES[(i + k) % len(Q1_CHOICES)]
            pose = []
            for arm in robot.arms:
                qa = np.array([q1 if arm.base[1] >= 0 else -q1, q2, q3])
                if not _arm_pose_ok(robot, arm, qa, lo, hi):
                    break
                pose.append(qa)
            if len(pose) == len(robot.arms):
                out.append(np.array(pose))
                break
    return out


# Slews for the damping: (joint index, the other joints' (q1, q2, q3) with this one's range).
# Joint 3 from link 3 raised to lowered with link 2 leaning forward (|g3| up to ~0.24 N m unloaded),
# joint 2 through the shoulder's range with link 3 bent up; q1 = 0.2 (mirrored for the right arm).
SLEWS = [(2, (0.2, -1.8, None), (1.0, 2.2)), (1, (0.2, None, 1.6), (-2.3, -1.3))]


def slew_tests(robot) -> list[tuple[int, np.ndarray, np.ndarray]]:
    """(joint, pose a, pose b) per slew, (A, n) poses, every point of the straight joint-space
    path valid for both arms (the arms' checks of calibration_poses)."""
    lo = np.array([j.limits[0] for j in robot.joints])
    hi = np.array([j.limits[1] for j in robot.joints])
    out = []
    for j, base, (qa_j, qb_j) in SLEWS:
        ends = []
        for qj in (qa_j, qb_j):
            pose = []
            for arm in robot.arms:
                q = np.array([x if x is not None else qj for x in base], dtype=float)
                q[0] = q[0] if arm.base[1] >= 0 else -q[0]
                pose.append(q)
            ends.append(np.array(pose))
        a, b = ends
        path = [a + f * (b - a) for f in np.linspace(0.0, 1.0, 25)]
        if all(_arm_pose_ok(robot, arm, p[i], lo, hi) for p in path
               for i, arm in enumerate(robot.arms)):
            out.append((j, a, b))
    return out


def slew_plan(robot, a, b, name: str):
    """Rest at a, then b handed to the servos at once (the firmware's WP_HANDOFF 0 gives the
    next waypoint ahead of its time) over the fastest segment the plan checks allow; a dwell."""
    from .plan import Plan, speed_capacity, validate
    cap = speed_capacity(robot)
    T = max(0.05, 1.02 * float(np.max(np.abs(b - a) / cap[None, :])))
    times = np.array([0.0, 0.3, 0.3 + T, 0.3 + T + 0.7])
    q = np.array([a, a, b, b])
    v = (b - a) / T
    qd = np.array([np.zeros_like(a), v, v, np.zeros_like(a)])
    K, (A, n) = len(times), a.shape
    ee = np.array([robot.ee_position(q[k, 0]) + np.asarray(robot.arms[0].base) for k in range(K)])
    plan = Plan(name=name, robot=robot, arm_names=tuple(x.name for x in robot.arms),
                active=tuple(True for _ in range(A)), times=times, q=q, qd=qd,
                qdd=np.zeros((K, A, n)), ff=np.zeros((K, A, n)), ee_des=ee)
    validate(plan, capacity=64, check_singular=False)
    return plan


def fit_slew(dq, dt, gdt, min_each: int = 2) -> dict | None:
    """Least squares of c dq - s S dt = -integral(g dt) over stretches of slewing (the steady
    slew c w = s S - g integrated: a stretch of dt seconds moved dq, g the model's gravity torque
    along it, s = sign(dq)): the damping c and S = stall - Coulomb at full drive. Positions, not
    differences of them, carry the result, so the pots' quantization enters once per stretch.
    None when either direction has fewer than `min_each` stretches."""
    dq, dt, gdt = (np.asarray(x, dtype=float) for x in (dq, dt, gdt))
    s = np.sign(dq)
    if min(np.sum(s > 0), np.sum(s < 0)) < min_each:
        return None
    X = np.column_stack([dq, -s * dt])
    (c, S), *_ = np.linalg.lstsq(X, -gdt, rcond=None)
    r = (X @ np.array([c, S]) + gdt) / dt
    return {"damping": float(c), "stall_eff": float(S), "no_load_speed_eff": float(S / c),
            "slew_samples": [int(np.sum(s > 0)), int(np.sum(s < 0))],
            "slew_residual_Nm": float(np.sqrt(np.mean(r ** 2)))}


SLEW_STRETCH = 4        # telemetry intervals per stretch (80 ms at 50 Hz)


def slew_rows(robot, rows, res: dict, prm: dict, joint: int, load: float = 0.0):
    """Stretches of one slew's telemetry rows, per channel of `joint`: runs of samples with the
    pulse at its final target and the joint > E_CLIP_RAD behind it, cut into SLEW_STRETCH
    intervals. Angles through the fitted potentiometers, g from the model at each sample
    (trapezoid). Returns {ch: (dq list, dt list, integral of g dt list)}."""
    model = robot.with_payload(load) if load > 0 else robot
    n, A = robot.n, len(robot.arms)
    out = {}
    t = np.array([r["time_boot_ms"] for r in rows], dtype=float) * 1e-3
    q = np.empty((len(rows), A * n))
    for c, ch in enumerate(CHANNELS[:A * n]):
        v = pot_volts(prm, ch, np.array([r[f"q_{ch}"] for r in rows]))
        q[:, c] = (v - res[ch]["pot_offset"]) / res[ch]["pot_gain"]
    for a in range(A):
        c = a * n + joint
        ch = CHANNELS[c]
        pulse = np.array([r[f"pulse_us_{ch}"] for r in rows])
        target = np.array([r[f"target_us_{ch}"] for r in rows])
        lag = servo_angle(prm, ch, pulse) - q[:, c]
        on = (pulse == target) & (np.abs(lag) > E_CLIP_RAD)
        g = np.array([model.g(q[i, a * n:(a + 1) * n])[joint] for i in range(len(rows))])
        runs, cur = [], []
        for i in range(len(rows)):
            if on[i] and (not cur or (np.sign(lag[i]) == np.sign(lag[cur[-1]])
                                      and t[i] > t[cur[-1]])):
                cur.append(i)
            else:
                runs.append(cur)
                cur = [i] if on[i] else []
        runs.append(cur)
        dqs, dts, gdts = [], [], []
        for run in runs:
            for k in range(0, len(run) - 1, SLEW_STRETCH):
                idx = run[k:k + SLEW_STRETCH + 1]
                if len(idx) < 2:
                    continue
                dq = q[idx[-1], c] - q[idx[0], c]
                if np.sign(dq) != np.sign(lag[idx[0]]):
                    continue
                dqs.append(float(dq))
                dts.append(float(t[idx[-1]] - t[idx[0]]))
                gdts.append(float(np.trapezoid(g[idx], t[idx])))
        prev = out.get(ch, ([], [], []))
        out[ch] = (prev[0] + dqs, prev[1] + dts, prev[2] + gdts)
    return out


# ---- the fit ----------------------------------------------------------------------------------

def fit_channel(V, q_servo, g, observable: bool, approach=None):
    """Least squares of V = O + G q - (G/k) g - (G b) sgn(g) for a joint gravity loads, or of
    V = O + G q - (G b) s for one it does not (s = +-1, the side the servo approached from: an
    unloaded servo stops at the edge of its deadband). Returns a dict."""
    V, q_servo, g = (np.asarray(x, dtype=float) for x in (V, q_servo, g))
    use = np.ones(len(V), dtype=bool)
    cols = [np.ones(len(V)), q_servo]
    if not observable and approach is not None:
        s = np.sign(np.asarray(approach, dtype=float))
        if min(np.sum(s > 0), np.sum(s < 0)) >= 3:
            cols.append(-s)
    band = False
    if observable:
        # the deadband shifts a loaded servo by b sgn(g): fitted when both signs occur at
        # enough poses, otherwise only the majority sign is used (b then moves the offset)
        use = np.abs(g) >= MIN_G_NM
        pos, neg = int(np.sum(use & (g > 0))), int(np.sum(use & (g < 0)))
        if min(pos, neg) >= 3:
            band = True
        else:
            use &= (g > 0) if pos > neg else (g < 0)
        cols.append(-g)
        if band:
            cols.append(-np.sign(g))
    X = np.column_stack(cols)[use]
    if len(X) < X.shape[1] + 1:
        raise UserError(f"calibration: {len(X)} usable poses for {X.shape[1]} unknowns")
    coef, *_ = np.linalg.lstsq(X, V[use], rcond=None)
    O, G = coef[0], coef[1]
    res = {"pot_offset": float(O), "pot_gain": float(G), "poses": int(use.sum()),
           "residual_mV": float(1e3 * np.sqrt(np.mean((X @ coef - V[use]) ** 2)))}
    if not observable and len(coef) > 2:
        res["deadband_rad"] = float(coef[2] / G)
    if observable:
        res["k_servo"] = float(G / coef[2]) if coef[2] > 0 else None
        res["deadband_rad"] = float(coef[3] / G) if band else None
        res["sag_range_rad"] = float(np.ptp(g[use]) / (G / coef[2])) if coef[2] > 0 else None
    return res


def fit(robot, samples, load: float = 0.0, iterations: int = 3) -> dict:
    """samples: list of dicts with V (6,), q_servo (6,). Returns {channel: result}."""
    model = robot.with_payload(load) if load > 0 else robot
    n, A = robot.n, len(robot.arms)
    V = np.array([s["V"] for s in samples])
    qs = np.array([s["q_servo"] for s in samples])
    approach = np.array([s.get("approach", np.zeros(A * n)) for s in samples])
    # a joint has observable stiffness when gravity loads it at some pose
    q_est = qs.copy()
    res = {}
    for _ in range(iterations):
        g = np.array([np.concatenate([model.g(q[a * n:(a + 1) * n]) for a in range(A)])
                      for q in q_est])
        res = {}
        for c, ch in enumerate(CHANNELS[:A * n]):
            observable = bool(np.max(np.abs(g[:, c])) >= 5 * MIN_G_NM)
            res[ch] = fit_channel(V[:, c], qs[:, c], g[:, c], observable, approach[:, c])
        q_est = np.column_stack([(V[:, c] - res[ch]["pot_offset"]) / res[ch]["pot_gain"]
                                 for c, ch in enumerate(CHANNELS[:A * n])])
    return res


# ---- measuring --------------------------------------------------------------------------------

def servo_angle(p: dict, ch: str, pulse_us):
    lo, hi = p[f"{ch}_PULSE_MIN"], p[f"{ch}_PULSE_MAX"]
    a0, a1 = p[f"{ch}_ANG_MIN"], p[f"{ch}_ANG_MAX"]
    return a0 + (np.asarray(pulse_us, dtype=float) - lo) * (a1 - a0) / (hi - lo)


def pot_volts(p: dict, ch: str, q_meas):
    return p[f"{ch}_POT_OFFS"] + p[f"{ch}_POT_GAIN"] * np.asarray(q_meas, dtype=float)


def hold_sample(runner, prm: dict, hold_s: float, timeout: float = 8.0) -> dict:
    """Wait until every pulse sits at its target for SETTLE_S, then average hold_s of telemetry
    (any pulse moving again restarts the wait)."""
    t_end = time.monotonic() + timeout
    settled_since, rows = None, []
    while time.monotonic() < t_end:
        for m in runner.poll():
            if m.get_type() != "SCOUT_TELEMETRY":
                continue
            now = time.monotonic()
            if list(m.pulse) != list(m.pulse_target):
                settled_since, rows = None, []
            elif settled_since is None:
                settled_since = now
            elif now - settled_since >= SETTLE_S:
                rows.append(m)
        if settled_since is not None and time.monotonic() - settled_since >= SETTLE_S + hold_s \
                and rows:
            break
    if not rows:
        raise RuntimeError(f"the servos did not settle at their targets within {timeout:g} s")
    q = np.mean([np.asarray(m.q, dtype=float) * Q_UNIT for m in rows], axis=0)
    pulse = np.mean([np.asarray(m.pulse, dtype=float) * 0.5 for m in rows], axis=0)
    V = np.array([pot_volts(prm, ch, q[c]) for c, ch in enumerate(CHANNELS)])
    qs = np.array([servo_angle(prm, ch, pulse[c]) for c, ch in enumerate(CHANNELS)])
    return {"V": V, "q_servo": qs, "q_meas": q, "pulse_us": pulse, "n": len(rows)}


def cmd_calibrate(args) -> int:
    from scout_model import load_robot
    robot = load_robot(args.robot)
    if args.apply:
        return apply_file(args, robot, Path(args.apply))
    if not (args.load >= 0 and math.isfinite(args.load)):
        raise UserError(f"--load {args.load}: expected a mass >= 0 kg")
    if not args.hold > 0:
        raise UserError(f"--hold {args.hold}: expected a positive number of seconds")
    poses = calibration_poses(robot)
    return measure(args, robot, poses)


def measure(args, robot, poses) -> int:
    from .link import LinkLost, params
    from .plan import PlanError, encode, joint_move
    from .record import Recorder
    from .run_folder import enter_session, new_dir
    from .runner import Interrupted, Runner, RunFailed
    from .session import Session
    out = Path(args.out) if args.out else Path("build") / "calibration" / time.strftime("%Y%m%d-%H%M%S")
    if out.exists() and any(out.iterdir()):
        raise UserError(f"--out {out}: exists and is not empty")
    created = None if out.exists() else new_dir(out)
    rec = Recorder(out, robot)
    rec.event("scout-host " + " ".join(sys.argv[1:]))
    say = lambda s: print(s, flush=True)
    samples = []
    session = Session(args, robot=robot, payload=Payload.point_masses(args.load), log_dir=out,
                      recorder=rec, say=say)
    enter_session(session, rec, out, created)
    old = signal.getsignal(signal.SIGINT)
    runner = Runner(session, rec, say)

    def on_sigint(sig, frame):
        if not runner.interrupted:
            runner.interrupted = True
        else:
            raise KeyboardInterrupt

    signal.signal(signal.SIGINT, on_sigint)
    try:
        link = session.link
        m = link.mavlink
        prm = params.get_all(link)
        if session.firmware.status.state in (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_HOLD):
            runner.command(m.SCOUT_CMD_STOP)
        say(f"calibrating: {len(poses)} poses, {args.hold:g} s each")
        for i, pose in enumerate(poses):
            tel = runner.telemetry()
            q_now = np.asarray(tel.q, dtype=float).reshape(pose.shape) * 1e-4
            try:
                mv = joint_move(robot, q_now, pose, min_duration=1.2, dwell=0.3, name=f"pose{i}")
            except PlanError as e:
                raise UserError(f"pose {i}: {e}") from None
            runner.drive(encode(mv), mv.duration, f"pose{i}")
            smp = hold_sample(runner, prm, args.hold)
            smp["pose"] = pose.reshape(-1)
            smp["approach"] = np.sign(pose - q_now).reshape(-1)   # the side each servo came from
            samples.append(smp)
            say(f"  pose {i + 1}/{len(poses)}: q = " + " ".join(f"{v:+.2f}" for v in pose[0])
                + f" ({smp['n']} samples)")
        slews = measure_slews(runner, robot, prm, say) if getattr(args, "damping", False) else None
        runner.command(m.SCOUT_CMD_STOP)
        res = fit(robot, samples, args.load)
        write_samples(out / "poses.csv", samples)
        if slews is not None:
            fit_damping(robot, res, prm, slews, args.load)
            write_slews(out / "slews.csv", slews)
        written = {}
        if not args.dry_run:
            written = write_params(link, res, prm)
            link.pump(0.5)                # the firmware's EEPROM save is under way
        write_toml(out / "calibration.toml", res, prm, robot, args, len(poses), written)
    except Interrupted:
        runner.stop_and_hold()
        print("scout-host: calibration interrupted; robot stopped and holding, nothing written "
              f"(records in {out})", file=sys.stderr)
        return 130
    except (LinkLost, RunFailed, RuntimeError) as e:
        raise UserError(f"calibration failed: {e} (records in {out})") from None
    finally:
        signal.signal(signal.SIGINT, old)
        session.__exit__(None, None, None)
        rec.finish()
    print_table(res, prm)
    print_damping(res)
    print(("parameters not written (--dry-run)" if args.dry_run else
           f"written to the firmware: {len(written)} parameters"))
    print(f"calibration file: {out / 'calibration.toml'}")
    return 0


def measure_slews(runner, robot, prm: dict, say) -> list:
    """Each slew of slew_tests there and back; returns [(joint, [telemetry row dicts])], the
    telemetry at SLEW_TELEM_HZ meanwhile."""
    from .link import params
    from .plan import PlanError, encode, joint_move
    tests = slew_tests(robot)
    rate0 = prm.get("TELEM_RATE_HZ")
    link = runner.s.link
    rows: list = []
    runner.rec.on_telemetry.append(rows.append)
    out = []
    try:
        if rate0 is not None and rate0 < SLEW_TELEM_HZ:
            params.set(link, "TELEM_RATE_HZ", SLEW_TELEM_HZ)
        say(f"damping: {len(tests)} slews there and back at full servo speed")
        for j, a, b in tests:
            tel = runner.telemetry()
            q_now = np.asarray(tel.q, dtype=float).reshape(a.shape) * 1e-4
            try:
                mv = joint_move(robot, q_now, a, min_duration=1.2, dwell=0.3, name=f"slew{j + 1}-start")
                legs = [slew_plan(robot, a, b, f"slew{j + 1}-there"), slew_plan(robot, b, a, f"slew{j + 1}-back")]
            except PlanError as e:
                raise UserError(f"slew of joint {j + 1}: {e}") from None
            runner.drive(encode(mv), mv.duration, mv.name)
            for leg in legs:
                del rows[:]
                runner.drive(encode(leg), leg.duration, leg.name)
                out.append((j, list(rows)))
            say(f"  joint {j + 1}: {sum(len(r) for jj, r in out if jj == j)} telemetry samples")
    finally:
        runner.rec.on_telemetry.remove(rows.append)
        if rate0 is not None and rate0 < SLEW_TELEM_HZ:
            params.set(link, "TELEM_RATE_HZ", rate0)
    return out


def fit_damping(robot, res: dict, prm: dict, slews: list, load: float = 0.0) -> None:
    """Adds each channel's damping result to res (see the module's docstring)."""
    n = robot.n
    per = {}
    for j, rows in slews:
        for ch, cols in slew_rows(robot, rows, res, prm, j, load).items():
            prev = per.get(ch, ([], [], []))
            per[ch] = tuple(p + x for p, x in zip(prev, cols))
    for c, ch in enumerate(CHANNELS[:len(robot.arms) * n]):
        j = c % n
        joint = robot.joints[j]
        model = joint.actuator.stall_torque / joint.actuator.no_load_speed + joint.friction.viscous
        r = res[ch]
        r["damping_model"] = model
        if ch not in per:
            r["damping_observable"] = False
            r["damping_note"] = ("no gravity torque on this joint (vertical axis): a slew shows only "
                                 "S / c, its no-load speed" if "k_servo" not in r else
                                 "not slewed")
            continue
        f = fit_slew(*per[ch])
        if f is None:
            r["damping_observable"] = False
            r["damping_note"] = (f"too few stretches on the motor line ({len(per[ch][0])}): "
                                 "is WP_HANDOFF 0 (NEXT)?")
            continue
        r.update(f)
        r["damping_observable"] = True
        k = r.get("k_servo")
        if k and f["stall_eff"] / k > E_CLIP_RAD:
            r["damping_note"] = (f"full drive needs {f['stall_eff'] / k:.3f} rad of error, more "
                                 f"than the {E_CLIP_RAD} rad the slew samples were chosen by")


def write_slews(path: Path, slews: list) -> None:
    if not any(rows for _, rows in slews):
        path.write_text("")
        return
    cols = ["slew", "joint"] + [k for k in slews[0][1][0] if k != "phase"] if slews[0][1] else \
        ["slew", "joint"]
    lines = [",".join(cols)]
    for i, (j, rows) in enumerate(slews):
        for r in rows:
            vals = [i, j + 1] + [r.get(k) for k in cols[2:]]
            lines.append(",".join(f"{v:.7g}" if isinstance(v, float) else str(v) for v in vals))
    path.write_text("\n".join(lines) + "\n")


def write_params(link, res: dict, prm: dict) -> dict:
    from .link import params
    written = {}
    for ch, r in res.items():
        for name, key in ((f"{ch}_POT_GAIN", "pot_gain"), (f"{ch}_POT_OFFS", "pot_offset"),
                          (f"{ch}_K_SERVO", "k_servo")):
            v = r.get(key)
            if v is None:
                continue
            try:
                written[name] = params.set(link, name, v)
            except params.ParamError as e:
                raise UserError(str(e)) from None
    return written


def apply_file(args, robot, path: Path) -> int:
    import tomllib
    from .link import params
    from .session import Session
    try:
        data = tomllib.loads(path.read_text())
    except OSError as e:
        raise UserError(f"{path}: cannot read: {e.strerror}") from None
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"{path}: not valid TOML: {e}") from None
    values = data.get("params")
    if not isinstance(values, dict) or not values:
        raise UserError(f"{path}: params: missing table of parameter values")
    for k, v in values.items():
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise UserError(f"{path}: params.{k}: expected a number, got {v!r}")
    with Session(args, robot=robot, say=lambda s: None) as s:
        known = params.get_all(s.link)
        for k in values:
            if k not in known:
                raise UserError(f"{path}: params.{k}: the firmware has no such parameter")
        for k, v in values.items():
            try:
                now = params.set(s.link, k, float(v))
            except params.ParamError as e:
                raise UserError(str(e)) from None
            print(f"{k:16s} {known[k]:.9g} -> {now:.9g}")
        s.link.pump(0.5)
    return 0


def write_samples(path: Path, samples) -> None:
    cols = (["pose"] + [f"cmd_{c}" for c in CHANNELS] + [f"q_servo_{c}" for c in CHANNELS]
            + [f"V_{c}" for c in CHANNELS] + [f"q_meas_{c}" for c in CHANNELS]
            + [f"pulse_us_{c}" for c in CHANNELS] + ["samples"])
    lines = [",".join(cols)]
    for i, s in enumerate(samples):
        vals = [i] + list(s["pose"]) + list(s["q_servo"]) + list(s["V"]) + list(s["q_meas"]) \
            + list(s["pulse_us"]) + [s["n"]]
        lines.append(",".join(f"{v:.7g}" if isinstance(v, float) else str(v) for v in vals))
    path.write_text("\n".join(lines) + "\n")


def write_toml(path: Path, res: dict, prm: dict, robot, args, n_poses: int, written: dict) -> None:
    L = [f"# scout-host calibrate, {time.strftime('%Y-%m-%d %H:%M:%S')}, robot {robot.name}, "
         f"{n_poses} poses, load {args.load:g} kg, on "
         f"{'the simulator' if not args.port else args.port}",
         "# Reference: each servo's pulse -> angle map (PULSE_MIN/MAX, ANG_MIN/MAX).",
         "# Apply again with: scout-host calibrate --apply THIS_FILE --port DEV", ""]
    for ch, r in res.items():
        L.append(f"[{ch}]")
        L.append(f"pot_gain = {r['pot_gain']:.7g}        # V/rad (was {prm[f'{ch}_POT_GAIN']:.7g})")
        L.append(f"pot_offset = {r['pot_offset']:.7g}      # V at 0 rad "
                 f"(was {prm[f'{ch}_POT_OFFS']:.7g})")
        if r.get("deadband_rad") is not None:
            L.append(f"deadband_half_rad = {r['deadband_rad']:.5g}")
        if "k_servo" in r and r["k_servo"] is not None:
            L.append(f"k_servo = {r['k_servo']:.7g}         # N m/rad (was {prm[f'{ch}_K_SERVO']:.7g})")
        else:
            L.append("k_servo_observable = false  # no gravity torque on this joint at any pose "
                     "(vertical axis): K_SERVO unchanged")
        L.append(f"poses = {r['poses']}")
        L.append(f"residual_mV = {r['residual_mV']:.3g}")
        if r.get("damping_observable"):
            L.append(f"damping = {r['damping']:.4g}          # N m s/rad at full drive: motor "
                     f"back-EMF + gear viscous (description: {r['damping_model']:.4g})")
            L.append(f"stall_minus_coulomb = {r['stall_eff']:.4g}   # N m")
            L.append(f"no_load_speed = {r['no_load_speed_eff']:.4g}       # rad/s, S / damping")
            L.append(f"slew_stretches = {r['slew_samples']}   # of {SLEW_STRETCH} telemetry intervals, "
                     "each direction")
            L.append(f"slew_residual_Nm = {r['slew_residual_Nm']:.3g}")
        elif "damping_observable" in r:
            L.append(f"damping_observable = false  # {r.get('damping_note', '')}")
        if "damping_observable" in r:
            L.append("# not observable: the damping inside the clip (drive style coast or brake), "
                     "a 10-25 ms lag below the telemetry's timing")
        L.append("")
    L.append("[params]")
    for ch, r in res.items():
        L.append(f"{ch}_POT_GAIN = {r['pot_gain']:.9g}")
        L.append(f"{ch}_POT_OFFS = {r['pot_offset']:.9g}")
        if r.get("k_servo") is not None:
            L.append(f"{ch}_K_SERVO = {r['k_servo']:.9g}")
    L.append("")
    L.append(f"# written to the firmware: {'yes' if written else 'no'}")
    path.write_text("\n".join(L) + "\n")


def print_damping(res: dict) -> None:
    if not any("damping_observable" in r for r in res.values()):
        return
    print(f"{'ch':3s} {'damping N m s/rad':>18s} {'(description)':>13s} {'S N m':>7s} "
          f"{'w_nl rad/s':>10s} {'stretches':>9s}")
    for ch, r in res.items():
        if r.get("damping_observable"):
            print(f"{ch:3s} {r['damping']:18.4f} {r['damping_model']:13.4f} {r['stall_eff']:7.3f} "
                  f"{r['no_load_speed_eff']:10.2f} {'/'.join(str(x) for x in r['slew_samples']):>9s}")
        else:
            print(f"{ch:3s} {'n/a':>18s} {r['damping_model']:13.4f}  {r.get('damping_note', '')}")
    print("not observable: the damping inside the clip (the amplifier's drive style) and the split "
          "between the motor's back-EMF and the gears' viscous friction")


def print_table(res: dict, prm: dict) -> None:
    print(f"{'ch':3s} {'pot gain V/rad':>15s} {'pot offset V':>13s} {'k_servo N m/rad':>16s} "
          f"{'poses':>5s} {'resid mV':>8s}")
    for ch, r in res.items():
        k = r.get("k_servo")
        ks = f"{k:9.3f}" if k is not None else "      n/a"
        print(f"{ch:3s} {r['pot_gain']:8.4f} ({prm[f'{ch}_POT_GAIN']:.4f}) "
              f"{r['pot_offset']:6.4f} ({prm[f'{ch}_POT_OFFS']:.3f}) {ks} "
              f"({prm[f'{ch}_K_SERVO']:6.2f}) {r['poses']:5d} {r['residual_mV']:8.2f}")
