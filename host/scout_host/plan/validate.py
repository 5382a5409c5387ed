"""Checks a plan must pass before anything is sent; each failure names the waypoint and why.

- times: strictly increasing once rounded to the firmware's milliseconds; uploaded whole
  (`capacity` given): within SCOUT_TRAJ_ITEM's uint16 range and at most the firmware's
  trajectory capacity; streamed (`capacity` None): any length, no segment longer than the
  stream queue's time window (SEGMENT_MS_MAX);
- workspace: every point reachable (the IK itself reports it, see planner.make_plan);
- singularity: the translational Jacobian's condition number at most COND_MAX;
- joint limits: every target inside the joint's soft limits (the firmware's Q_MIN/Q_MAX
  defaults come from the same description);
- servo speed: at every waypoint, and on every segment as the firmware interpolates it, no
  joint faster than its servo can turn (the smaller of the study's no-load speed and the
  servo's datasheet speed);
- torque: the inverse-dynamics torque above the stall torque is a warning, not a refusal (an
  overload run is a legitimate experiment: the study's "failure of motion").
"""
from __future__ import annotations

import numpy as np

from ..link.contract import Q_ABS_MAX

COND_MAX = 50.0         # Scout: ~5 on line_traj; 133 at q3 = 0.05 rad (arm stretched)
T_MS_MAX = 65535        # SCOUT_TRAJ_ITEM.t_ms is uint16
SEGMENT_MS_MAX = 65535  # a stream's queue keeps its times in uint16 ms from its first point


class PlanError(ValueError):
    """A plan cannot be run; the message names the arm, the waypoint and the reason."""


def speed_capacity(robot) -> np.ndarray:
    """rad/s per joint: min(study's no-load speed, datasheet speed of the servo)."""
    cap = []
    for j in robot.joints:
        c = j.actuator.no_load_speed
        if j.servo is not None:
            c = min(c, j.servo.datasheet_no_load_speed)
        cap.append(c)
    return np.array(cap)


def _where(plan, k: int) -> str:
    return f"waypoint {k} (t = {plan.times[k]:.3f} s)"


def validate(plan, capacity: int | None = 64, check_singular: bool = True) -> None:
    robot = plan.robot
    K = plan.count
    if K < 2:
        raise PlanError(f"{plan.name}: {K} waypoint(s); need at least 2")
    if capacity is not None and K > capacity:
        raise PlanError(f"{plan.name}: {K} waypoints, the firmware holds at most {capacity} "
                        f"(use --points {capacity} or fewer)")
    t = plan.times
    t_ms = np.rint(t * 1000.0)
    if t[0] < 0:
        raise PlanError(f"{plan.name}: {_where(plan, 0)}: negative time")
    for k in range(1, K):
        if not t[k] > t[k - 1]:
            raise PlanError(f"{plan.name}: {_where(plan, k)}: time not after waypoint {k - 1}'s "
                            f"({t[k - 1]:.3f} s): time stamps must increase strictly")
        if not t_ms[k] > t_ms[k - 1]:
            raise PlanError(f"{plan.name}: {_where(plan, k)}: less than 1 ms after waypoint {k - 1} "
                            "(the firmware's time unit): use fewer --points")
    if capacity is None:
        long = np.flatnonzero(np.diff(t_ms) > SEGMENT_MS_MAX)
        if long.size:
            k = int(long[0]) + 1
            raise PlanError(f"{plan.name}: {_where(plan, k)}: more than {SEGMENT_MS_MAX / 1000:.3f} s "
                            f"after waypoint {k - 1} (the stream queue's time window)")
    elif t_ms[-1] > T_MS_MAX:
        raise PlanError(f"{plan.name}: {_where(plan, K - 1)}: the firmware's waypoint times end at "
                        f"{T_MS_MAX / 1000:.3f} s")
    cap = speed_capacity(robot)
    for a, on in enumerate(plan.active):
        if not on:
            continue
        arm = plan.arm_names[a]
        q, qd = plan.q[:, a], plan.qd[:, a]
        for k in range(K):
            for j, joint in enumerate(robot.joints):
                lo, hi = joint.limits
                v = q[k, j]
                if not (lo <= v <= hi) or abs(v) > Q_ABS_MAX:
                    raise PlanError(f"{plan.name}: {arm} arm: {_where(plan, k)}: joint {j + 1} "
                                    f"({joint.name}) = {v:.4f} rad is outside its limits "
                                    f"[{lo}, {hi}] rad")
            if check_singular:
                c = np.linalg.cond(robot.jacobian(q[k])[:3])
                if not c <= COND_MAX:
                    raise PlanError(f"{plan.name}: {arm} arm: {_where(plan, k)}: too close to a "
                                    f"singularity (Jacobian condition number {c:.0f} > {COND_MAX:.0f}; "
                                    "arm stretched, folded or over its base)")
            for j, joint in enumerate(robot.joints):
                if abs(qd[k, j]) > cap[j]:
                    raise PlanError(f"{plan.name}: {arm} arm: {_where(plan, k)}: joint {j + 1} "
                                    f"({joint.name}) needs {abs(qd[k, j]):.2f} rad/s, beyond its "
                                    f"servo's {cap[j]:.2f} rad/s: slow the trajectory down")
        seg = np.abs(np.diff(q, axis=0)) / np.diff(t)[:, None]
        for k, j in zip(*np.nonzero(seg > cap[None, :])):
            raise PlanError(f"{plan.name}: {arm} arm: segment from waypoint {k} to {k + 1} "
                            f"(t = {t[k]:.3f}..{t[k + 1]:.3f} s): joint {j + 1} "
                            f"({robot.joints[j].name}) moves at {seg[k, j]:.2f} rad/s, beyond its "
                            f"servo's {cap[j]:.2f} rad/s")
        if plan.torque_est is not None:
            stall = robot.u_stall
            over = np.abs(plan.torque_est[:, a]) > stall[None, :]
            if over.any():
                k, j = (int(x[0]) for x in np.nonzero(over))
                plan.warnings.append(
                    f"{arm} arm: {_where(plan, k)}: joint {j + 1} needs "
                    f"{abs(plan.torque_est[k, a, j]):.2f} N m, above its stall torque "
                    f"{stall[j]:.2f} N m in the model: expect the servo to stall or sag")
