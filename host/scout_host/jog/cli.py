"""`scout-host jog`: move the end effector(s) in Cartesian steps from the keyboard.

Each key press moves the jogged end effector(s) one step (--step mm) in the robot's world frame;
the joints come from the planner's IK on the host and stream to the firmware as short-horizon
setpoints (a point every 50 ms, at most 2 ahead; jog/loop.py says why). With --arms both, both
end effectors move by the same step. A step past the workspace (out of reach, a joint's soft
limit, a singularity) is refused with the limit named, and nothing is sent for it. With no key
pressed the firmware holds the last setpoint (its stream queue runs dry: the deadman); if the
host goes away its heartbeats stop and the firmware holds (HOLD). q or Ctrl-C ends the jog: the
robot holds where it is (STOP: the servos keep their pulses).

The session folder (like a run's: run.tlog, telemetry.csv, events.log, summary.json) is
build/runs/STAMP-jog-ARMS unless --out says otherwise.

Gamepads: not supported yet. A well-kept library exists (python-evdev, on PyPI), but it is not
installed here and this machine has no /dev/input at all, so a gamepad path could be neither
run nor tested; it would be one more key source (read(now) -> key names, jog/keys.py).

Exit status: 0 ended by q or Ctrl-C; 1 the firmware stopped the jog (held, reset, refused a
point); 2 bad input or port problems; 3 the link was lost.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np

from ..errors import UserError
from .keys import key_help
from .loop import DEFAULT_SPEED_MM_S, DEFAULT_STEP_MM

EXIT_OK, EXIT_FAILED, EXIT_USER, EXIT_LINK = 0, 1, 2, 3

EXAMPLES = """examples:
  scout-host jog                              # both arms, on the simulator
  scout-host jog --arms left --step 5         # the left arm, 5 mm per key press
  scout-host jog --port /dev/ttyACM0 --speed 20
  scout-host jog --port /dev/ttyACM0 --sign-key robot.key

""" + key_help()


def register(sub) -> None:
    from ..plan import ARM_CHOICES
    from ..session import add_link_args
    p = sub.add_parser("jog", help="move the end effector(s) from the keyboard (live setpoints)",
                       description=__doc__, epilog=EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--robot", default="scout3", help="robot description (default scout3)")
    p.add_argument("--arms", choices=ARM_CHOICES, default="both",
                   help="arms that jog (default both, moving together); the other holds its pose")
    p.add_argument("--step", type=float, default=DEFAULT_STEP_MM, metavar="MM",
                   help=f"Cartesian step per key press, mm (default {DEFAULT_STEP_MM:g}; - and + "
                        "halve and double it while jogging)")
    p.add_argument("--speed", type=float, default=DEFAULT_SPEED_MM_S, metavar="MM_S",
                   help=f"end-effector speed limit, mm/s (default {DEFAULT_SPEED_MM_S:g}); joints "
                        "are further kept under half their servo's speed")
    p.add_argument("--out", metavar="DIR", help="session folder (default build/runs/STAMP-jog-ARMS)")
    add_link_args(p)
    p.set_defaults(fn=cmd_jog)


def cmd_jog(args) -> int:
    from scout_model import load_robot

    from ..link import LinkLost
    from ..link.contract import Q_UNIT
    from ..plan import resolve_arms
    from ..plan.validate import PlanError
    from ..record import Recorder, write_json_atomic
    from ..run_folder import enter_session, run_dir
    from ..run_report import json_safe
    from ..runner import RunFailed, Runner, firmware_info
    from ..session import Session
    from .keys import TerminalKeys
    from .loop import JogLoop, JogStopped, check_options, wall_clock_status
    from .stepper import JogRefused

    check_options(args.step, args.speed)
    robot = load_robot(args.robot)
    try:
        active = resolve_arms(robot, args.arms)
    except PlanError as e:
        raise UserError(str(e)) from None
    if not sys.stdin.isatty():
        raise UserError("scout-host jog reads keys from a terminal: stdin is not a tty")
    out, created = run_dir(args.out, "jog", args.arms)
    tty = sys.stderr.isatty()

    def say(text: str) -> None:
        sys.stderr.write(("\r\x1b[K" if tty else "") + text + "\n")
        sys.stderr.flush()

    rec = Recorder(out, robot)
    rec.event("scout-host " + " ".join(sys.argv[1:]))
    session = Session(args, robot=robot, log_dir=out, recorder=rec, say=say)
    summary = {"command": "jog", "arms": args.arms, "step_mm": args.step, "speed_mm_s": args.speed,
               "target": args.port or "simulator", "run_dir": str(out)}
    outcome, message, code = "ended", "", EXIT_OK
    loop = None
    enter_session(session, rec, out, created)
    try:
        runner = Runner(session, rec, say)
        fw = session.firmware
        m = session.link.mavlink
        prm = firmware_info(session.link, fw)["params"]
        if fw.status.state in (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_HOLD, m.SCOUT_STATE_DONE):
            runner.command(m.SCOUT_CMD_STOP)
        tel = runner.telemetry()
        q_now = np.asarray(tel.q, dtype=float).reshape(len(robot.arms), robot.n) * Q_UNIT
        with TerminalKeys() as keys:
            try:
                loop = JogLoop(session.link, robot, q_now, active, keys, prm=prm,
                               step_mm=args.step, speed_mm_s=args.speed, poll=runner.poll,
                               say=say, status=wall_clock_status(sys.stderr) if tty else None,
                               log=rec.event)
            except JogRefused as e:
                raise UserError(f"cannot jog: {e}") from None
            loop.start()
            say(f"jogging arms {args.arms} ({args.step:g} mm a press, at most {args.speed:g} "
                "mm/s); h for the keys, q to end")
            try:
                loop.run()
            except KeyboardInterrupt:
                pass
        message = f"ended by the user; robot: {loop.stop()}"
    except (JogStopped, RunFailed) as e:
        outcome, code, message = "failed", EXIT_FAILED, str(e)
        if loop is not None:
            message += f"; robot: {loop.stop()}"
    except LinkLost as e:
        outcome, code, message = "link_lost", EXIT_LINK, f"link lost: {e}"
    except KeyboardInterrupt:
        message = "interrupted before the jog started"
    except UserError as e:
        outcome, code, message = "error", EXIT_USER, str(e)
    finally:
        session.__exit__(None, None, None)
        if loop is not None:
            summary.update(loop.summary())
        summary["link"] = session.link.stats.as_dict() if session.link is not None else None
        summary["outcome"], summary["message"] = outcome, message
        rec.event(f"outcome {outcome}: {message}")
        rec.finish()
        write_json_atomic(out / "summary.json", json_safe(summary))
    say(f"jog {outcome}: {message}")
    if loop is not None:
        s = loop.summary()
        say(f"  {s['setpoints']} setpoints sent, {s['refusals']} steps refused, "
            f"{s['idle_holds']} idle holds; end effector(s): {s['end_effector_m']} m")
    say(f"session folder: {out}")
    if code == EXIT_USER:
        print(f"scout-host: error: {message}", file=sys.stderr)
    return code
