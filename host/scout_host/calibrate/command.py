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

from ..errors import UserError
from ..link.contract import CHANNELS, Q_UNIT
from .fit import fit, fit_damping, pot_volts, servo_angle
from .poses import calibration_poses, slew_plan, slew_tests
from .report import print_damping, print_table, write_samples, write_slews, write_toml

SETTLE_S = 0.3          # pulses at their targets this long before sampling
HOLD_S = 1.0            # averaging window per pose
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
    from ..session import add_link_args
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
    from ..link import LinkLost, params
    from ..plan import PlanError, encode, joint_move
    from ..record import Recorder
    from ..run_folder import enter_session, new_dir
    from ..runner import Interrupted, Runner, RunFailed
    from ..session import Session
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
    from ..link import params
    from ..plan import PlanError, encode, joint_move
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



def write_params(link, res: dict, prm: dict) -> dict:
    from ..link import params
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
    from scout_model.files import read_toml

    from ..link import params
    from ..session import Session
    data, _ = read_toml(path, UserError)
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


