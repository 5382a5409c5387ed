"""`scout-host run TRAJ`: plan -> connect -> approach -> upload -> start -> record -> summary.

Steps: the plan is made and validated before anything is written or sent. Then the run folder
is created, the link opened (the simulator started when there is no --port) and recorded from
its first frame, the arms moved from where they are to the trajectory's start (a slow
joint-space minimum-jerk move, its own small trajectory), the trajectory uploaded and started,
and its telemetry recorded with a progress bar until the firmware reports DONE and the
servos have settled. Ctrl-C stops the robot (STOP, then HOLD: the servos keep their pulses).
A link that dies is reported and everything recorded so far stays valid.

The run folder: plan.json (waypoints, feed-forward, load shares), run.tlog (every MAVLink
frame both ways; mavlogdump reads it, `python -m scout_host.link.logdump` names our
messages), telemetry.csv and .npz (decoded, with end-effector positions and errors),
status.csv, events.log, summary.txt / summary.json, plots/*.png. On the simulator, two arms
with a load hold one object through its grasp model, from the trajectory's first pose.

Exit status: 0 success; 1 the motion failed (tracking error beyond --tolerance-mm, the
firmware held or reset); 2 bad input, port problems, a rejected trajectory; 3 the link was
lost; 130 interrupted by Ctrl-C.
"""
from __future__ import annotations

import argparse
import signal
import sys

import numpy as np

from scout_model.payload import Payload

from . import live
from .errors import UserError
from .link.contract import Q_UNIT
from .run_folder import enter_session, run_dir
from .run_report import json_safe, metrics, summary_text
from .runner import Interrupted, Progress, RunFailed, check_firmware_limits, firmware_info
from .stream_drive import StreamingRunner, choose_mode, stream_summary

EXIT_OK, EXIT_FAILED, EXIT_USER, EXIT_LINK, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
SKIP_APPROACH_RAD = 0.02      # already at the start: no approach move
STUDY = {("line_traj", "left", 0.09): "14 mm (study, real robot, left arm, 0.09 kg)",
         ("line_traj", "both", 0.3): "< 20 mm (study, real robot, both arms, 0.3 kg)"}

EXAMPLES = """examples:
  scout-host run line_traj                          # both arms, no load, on the simulator
  scout-host run line_traj --arms left --load 0.09  # the study's single-arm experiment
  scout-host run line_traj --arms both --load 0.3 --qbar 1 1
  scout-host run my_points.csv --arms right --out build/runs/try1
  scout-host run circle --port /dev/ttyACM0         # a real Mega
"""


def register(sub) -> None:
    from .session import add_link_args
    p = sub.add_parser("run", help="plan, upload, run and record a trajectory (simulator by default)",
                       description=__doc__, epilog=EXAMPLES,
                       formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("traj", metavar="TRAJ", help="trajectory name (scout-host traj list) or a "
                                                "TOML / CSV file of points and times")
    add_plan_args(p)
    p.add_argument("--out", metavar="DIR", help="run folder (default build/runs/STAMP-TRAJ-ARMS)")
    p.add_argument("--tolerance-mm", type=float, default=30.0, metavar="MM",
                   help="peak end-effector error above which the run counts as failed (default "
                        "30; the study measured 14 mm with one arm and < 20 mm with two)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures (scout-host plot "
                                                            "makes them later)")
    p.add_argument("--live", action="store_true",
                   help="show joints, end-effector error, torque and speed commands in a window "
                        "while the run goes (matplotlib); without a display it says so and the "
                        "run goes on; MPLBACKEND=Agg draws it offscreen. Its last frame: "
                        "plots/live.png")
    add_link_args(p)
    p.set_defaults(fn=cmd_run)


def add_plan_args(p) -> None:
    from .plan import ARM_CHOICES, DEFAULT_POINTS
    p.add_argument("--robot", default="scout3", help="robot description (default scout3)")
    p.add_argument("--arms", choices=ARM_CHOICES, default="both",
                   help="arms that follow the trajectory (default both); the other holds its pose")
    p.add_argument("--load", type=float, default=0.0, metavar="KG",
                   help="payload at the end effector(s), kg (both arms: one object they share)")
    p.add_argument("--points", type=int, default=None, metavar="N",
                   help=f"waypoints (default {DEFAULT_POINTS}; a points file: its own points)")
    p.add_argument("--qbar", nargs=2, metavar=("LEFT", "RIGHT"), default=None,
                   help="load-distribution weights Qbar per arm: a number (times I) or w1,w2,w3 "
                        "(default: the description's, I)")
    p.add_argument("--share", choices=("old", "equal"), default="old",
                   help="two-arm load sharing: optimal load distribution (default) or an equal "
                        "split without internal force")


def parse_qbar(values):
    if values is None:
        return None
    out = []
    for v in values:
        try:
            out.append([float(x) for x in v.split(",")])
        except ValueError:
            raise UserError(f"--qbar {v}: expected a number or w1,w2,w3") from None
    return out


def build_plan(args):
    """Robot, trajectory and validated plan from the shared options (UserError on bad input)."""
    from scout_model import load_robot
    from scout_model.trajectory import load_trajectory
    from .plan import PlanError, make_plan
    robot = load_robot(args.robot)
    traj = load_trajectory(args.traj)
    try:
        plan = make_plan(robot, traj, arms=args.arms, load=args.load, points=args.points,
                         qbars=parse_qbar(args.qbar), share=args.share, capacity=None)
    except PlanError as e:
        raise UserError(f"trajectory refused, nothing sent: {e}") from None
    return robot, traj, plan


def sim_setup(plan) -> dict:
    """How the simulator carries the load: a lone arm holds it as a point mass; two arms hold
    one object through the grasp model, starting where the trajectory starts (the grasp's
    offsets are fixed when it closes)."""
    payload = Payload.for_arms(plan.load, plan.active)
    return {"payload": payload, "q0": plan.q[0] if payload.grasped else None}


def cmd_run(args) -> int:
    from .record import Recorder, write_json_atomic
    from .session import Session
    from .link import LinkLost, UploadRejected
    from .plan import PlanError, encode, joint_move, static_feedforward

    robot, traj, plan = build_plan(args)           # nothing written before this succeeds
    for w in plan.warnings:
        print(f"warning: {w}", file=sys.stderr)
    out, created = run_dir(args.out, traj.name, args.arms)
    say = lambda s: print(s, flush=True)
    rec = Recorder(out, robot)
    rec.event("scout-host " + " ".join(sys.argv[1:]))
    plans = {"main": plan.to_json()}
    write_json_atomic(out / "plan.json", plans)
    summary = {"trajectory": traj.name, "trajectory_file": traj.path, "arms": args.arms,
               "load_kg": args.load, "points": plan.count, "duration_s": plan.duration,
               "share": plan.share, "tolerance_mm": args.tolerance_mm,
               "target": "simulator" if not args.port else args.port, "run_dir": str(out)}
    outcome, message, code = "success", "", EXIT_OK
    session = Session(args, robot=robot, log_dir=out, recorder=rec, say=say,
                      **sim_setup(plan))
    old_handler = signal.getsignal(signal.SIGINT)
    runner = None
    main_info = None

    def on_sigint(sig, frame):
        if runner is not None and not runner.interrupted:
            runner.interrupted = True
            print("\nscout-host: Ctrl-C: stopping the robot (Ctrl-C again to abort at once)",
                  file=sys.stderr, flush=True)
        else:
            raise KeyboardInterrupt

    # started first: the window opens while the robot connects and sees its first telemetry
    view = live.start(args, robot, plan.active, f"scout-host run {traj.name}, arms "
                      f"{args.arms}", save_dir=out)
    if view is not None:
        rec.on_telemetry.append(view.push)
    try:
        enter_session(session, rec, out, created)
    except BaseException:
        if view is not None:
            view.abort()                # nothing ran: no window, nothing left in the folder
        raise
    try:
        runner = StreamingRunner(session, rec, say, out, robot)
        signal.signal(signal.SIGINT, on_sigint)
        fw = session.firmware
        m = session.link.mavlink
        say(f"connected: Scout firmware, system {fw.sysid}, law {fw.status.law}, "
            f"state {runner.state_name(fw.status.state)}, capacity {fw.status.traj_capacity} "
            "waypoints")
        rec.event(f"connected to system {fw.sysid} on {session.link.port.name}")
        summary["firmware"] = firmware_info(session.link, fw)
        mode = choose_mode(plan.count, 1000 * plan.duration, fw.status.traj_capacity)
        runner.stream_main = mode == "stream"
        runner.prm = summary["firmware"]["params"]
        summary["mode"] = mode
        rec.event(f"mode {mode}: {plan.count} waypoints, {plan.duration:g} s, the firmware "
                  f"holds {fw.status.traj_capacity}")
        if fw.status.state in (m.SCOUT_STATE_RUNNING, m.SCOUT_STATE_HOLD):
            runner.command(m.SCOUT_CMD_STOP)
        tel = runner.telemetry()
        q_now = np.asarray(tel.q, dtype=float).reshape(len(robot.arms), robot.n) * Q_UNIT
        start = plan.q[0].copy()
        for a, on in enumerate(plan.active):
            if not on:
                start[a] = q_now[a]
        enc_main = encode(plan, hold_q=q_now)
        prm = summary["firmware"]["params"]
        check_firmware_limits(enc_main, prm, "the trajectory")
        # approach: from where the arms are to the trajectory's start
        if np.max(np.abs(start - q_now)) > SKIP_APPROACH_RAD:
            try:
                app = joint_move(robot, q_now, start)
            except PlanError as e:
                raise UserError(f"cannot move to the trajectory's start: {e}") from None
            ff = static_feedforward(robot, plan, app.q)
            enc_app = encode(app, ff=ff)
            check_firmware_limits(enc_app, prm, "the move to the start pose")
            plans["approach"] = app.to_json()
            write_json_atomic(out / "plan.json", plans)
            say(f"moving to the start pose ({app.duration:.1f} s) ...")
            runner.drive(enc_app, app.duration, "approach")
        ref = lambda t: np.repeat(traj.position([min(max(t, 0.0), plan.duration)]),
                                  len(robot.arms), axis=0)
        say(f"running {traj.name} ({mode}ed): {plan.count} waypoints in {plan.duration:g} s, arms "
            f"{args.arms}, load {args.load:g} kg" + (f", {plan.share} load sharing"
                                                     if plan.share not in ("none",) else ""))
        main_info = runner.drive(enc_main, plan.duration, "main", reference=ref,
                                 active=plan.active, progress=Progress(plan.duration))
        main_info["status_end"] = runner.wait_status()
        runner.command(m.SCOUT_CMD_STOP)       # end the run; the servos hold where they are
    except Interrupted:
        outcome, code = "interrupted", EXIT_INTERRUPTED
        _end_progress(runner)
        what = runner.stop_and_hold() if runner is not None else "not connected"
        message = f"interrupted by Ctrl-C{_when(rec)}; robot: {what}"
    except LinkLost as e:
        outcome, code = "link_lost", EXIT_LINK
        _end_progress(runner)
        message = f"link lost{_when(rec)}: {e}"
    except UploadRejected as e:
        outcome, code = "rejected", EXIT_USER
        message = str(e)
    except RunFailed as e:
        outcome, code = e.outcome, EXIT_FAILED
        _end_progress(runner)
        message = str(e)
        if runner is not None and e.outcome not in ("firmware_reset",):
            message += f"; robot: {runner.stop_and_hold()}"
    except UserError as e:
        outcome, code, message = "error", EXIT_USER, str(e)
    except KeyboardInterrupt:
        _end_progress(runner)
        outcome, code = "interrupted", EXIT_INTERRUPTED
        message = ("aborted by a second Ctrl-C; the robot was not told to stop: the firmware "
                   "holds by itself once the host's heartbeats stop (HB_TIMEOUT_MS)")
    finally:
        signal.signal(signal.SIGINT, old_handler)
        session.__exit__(None, None, None)
        if runner is not None:
            summary["link"] = session.link.stats.as_dict()
            runner.close()
            if runner.streamer is not None:
                summary["stream"] = stream_summary(runner, plan.duration, args.baud)
        if view is not None:
            summary["live_view"] = view.close()
            rec.event(live.summary_line(summary["live_view"]))
            say(live.summary_line(summary["live_view"]))
        rec.event(f"outcome {outcome}: {message or 'completed'}")
        rec.finish()
    summary.update(metrics(out, plan, main_info, rec))
    if outcome == "success":
        bad = {a: v for a, v in summary.get("peak_error_mm", {}).items()
               if v is None or v > args.tolerance_mm}
        if bad:
            outcome, code = "tracking_failed", EXIT_FAILED
            message = ("peak end-effector error beyond the tolerance of "
                       f"{args.tolerance_mm:g} mm: " + ", ".join(
                           f"{a} {v:.1f} mm" if v is not None else f"{a} not measured"
                           for a, v in bad.items()))
    summary["outcome"] = outcome
    summary["message"] = message or "completed"
    summary["study"] = STUDY.get((traj.name, args.arms, round(args.load, 3)))
    write_json_atomic(out / "summary.json", json_safe(summary))
    text = summary_text(summary)
    (out / "summary.txt").write_text(text + "\n")
    if not args.no_plots and (out / "telemetry.csv").exists():
        try:
            from .plots import plot_run
            plot_run(out)
        except Exception as e:        # figures are a convenience: never lose a summary to them
            print(f"warning: plots failed: {e} (retry: scout-host plot {out})", file=sys.stderr)
    print(text)
    print(f"run folder: {out}")
    return code


def _end_progress(runner) -> None:
    if runner is not None and runner.progress is not None:
        runner.progress.done()


def _when(rec) -> str:
    """` at t = 1.23 s of the motion` from the last telemetry of the main phase."""
    m = rec.last_telemetry
    if m is None or rec.phase != "main":
        return f" during the {rec.phase} phase" if rec.phase not in ("idle",) else ""
    return f" at t = {m.traj_time_ms / 1000:.2f} s of the motion"


