"""A run's plan: the trajectory sampled into waypoints for every arm, with feed-forward shares.

Waypoint k of arm a: time t_k, joints q (the one IK, scout_model.ik.joint_samples, with the
arm's base from the robot description), qd and qdd from the analytic profile, the object's
feed-forward torque share. Arms that do not take part hold the pose they are in (filled in when
the firmware reports it: `Plan.channels(hold_q)`). Everything is validated before anything is
sent (`validate.py`); `encode()` turns a plan into the firmware's integer waypoints.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

import numpy as np

from ..link.contract import FF_COUNTS, Q_PER_RAD
from . import loadshare
from .validate import PlanError, validate

DEFAULT_POINTS = 20          # experiment.md: 20 points in 3 s
ARM_CHOICES = ("left", "right", "both")


@dataclass
class Plan:
    """Waypoints of one motion. Arrays are indexed [waypoint, arm, joint] over every arm of
    the description (the firmware's channel order: arm-major, L1 L2 L3 R1 R2 R3)."""
    name: str
    robot: object
    arm_names: tuple[str, ...]          # every arm of the description, channel order
    active: tuple[bool, ...]            # which arms follow the trajectory
    times: np.ndarray                   # (K,) s
    q: np.ndarray                       # (K, A, n) rad (NaN for arms that hold)
    qd: np.ndarray
    qdd: np.ndarray
    ff: np.ndarray                      # (K, A, n) N m, object part -J^T f_e,i
    ee_des: np.ndarray                  # (K, 3) world frame, m (the trajectory's points)
    load: float = 0.0                   # kg
    share: str = "none"                 # none | old | equal
    f_e: np.ndarray | None = None       # (K, 3) the object's wrench on the end effectors
    f_e_arm: np.ndarray | None = None   # (K, A, 3) each arm's share
    internal: np.ndarray | None = None  # (K, 3) internal (squeeze) force of the OLD
    torque_est: np.ndarray | None = None  # (K, A, n) inverse dynamics: law's part + ff
    traj: object = None                 # the Trajectory (None for joint-space moves)
    warnings: list[str] = field(default_factory=list)

    @property
    def count(self) -> int:
        return len(self.times)

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    @property
    def active_names(self) -> list[str]:
        return [a for a, on in zip(self.arm_names, self.active) if on]

    def channels(self, hold_q=None) -> np.ndarray:
        """(K, A*n) joint targets; arms that hold get hold_q (their measured pose)."""
        q = self.q.copy()
        for a, on in enumerate(self.active):
            if not on:
                if hold_q is None:
                    raise ValueError(f"arm {self.arm_names[a]} holds: its measured pose is needed")
                q[:, a, :] = np.asarray(hold_q, dtype=float).reshape(len(self.active), -1)[a]
        return q.reshape(len(self.times), -1)

    def to_json(self) -> dict:
        f = lambda x: None if x is None else np.round(np.asarray(x, dtype=float), 9).tolist()
        return {"name": self.name, "robot": self.robot.name, "arms": list(self.arm_names),
                "active": list(self.active), "load_kg": self.load, "share": self.share,
                "times": f(self.times), "q": f(self.q), "qd": f(self.qd), "qdd": f(self.qdd),
                "ff": f(self.ff), "ee_des": f(self.ee_des), "f_e": f(self.f_e),
                "f_e_arm": f(self.f_e_arm), "internal": f(self.internal),
                "torque_est": f(self.torque_est), "warnings": self.warnings,
                "trajectory": getattr(self.traj, "path", None)}


def resolve_arms(robot, arms: str) -> tuple[bool, ...]:
    names = [a.name for a in robot.arms]
    if arms == "both":
        return tuple(True for _ in names)
    if arms not in names:
        raise PlanError(f"--arms {arms}: {robot.name} has arms {', '.join(names)} (or both)")
    return tuple(n == arms for n in names)


def waypoint_times(traj, points: int | None) -> np.ndarray:
    """N evenly spaced times over the motion (the last at its end); a points trajectory
    without an explicit count uses its own points."""
    if points is None:
        if getattr(traj, "knots", ()):
            return np.asarray(traj.knots, dtype=float)
        points = DEFAULT_POINTS
    if points < 2:
        raise PlanError(f"--points {points}: need at least 2 waypoints")
    return traj.times(points)


def _qbar(robot, qbar) -> np.ndarray:
    if qbar is None:
        return np.diag(robot.spec.control.Qbar_diag)
    v = np.atleast_1d(np.asarray(qbar, dtype=float))
    if v.size == 1:
        v = np.full(robot.n, float(v[0]))
    if v.shape != (robot.n,) or not np.all(v > 0) or not np.all(np.isfinite(v)):
        raise PlanError(f"--qbar: expected one positive weight or {robot.n} (a diagonal), got "
                        f"{np.asarray(qbar).tolist()}")
    return np.diag(v)


def _ik_message(traj, arm: str, msg: str) -> str:
    """joint_samples reports `NAME: sample k at t = T s: why`; sample k is waypoint k."""
    m = re.match(rf"{re.escape(traj.name)}: sample (\d+) at t = ([-\d.]+) s: (.*)", msg, re.S)
    if not m:
        return f"{traj.name}: {arm} arm: {msg}"
    return f"{traj.name}: {arm} arm: waypoint {m.group(1)} (t = {float(m.group(2)):.3f} s): {m.group(3)}"


def make_plan(robot, traj, arms: str = "both", load: float = 0.0, points: int | None = None,
              qbars=None, share: str = "old", capacity: int | None = 64) -> Plan:
    """Sample, share the load, validate. Raises PlanError (naming the waypoint) when invalid.
    capacity None: the plan is streamed (any length; validate.py)."""
    from scout_model.ik import IKError, joint_samples

    active = resolve_arms(robot, arms)
    if traj.dim != 3:
        raise PlanError(f"{traj.path}: {traj.dim} coordinates per point; {robot.name}'s end effector "
                        "takes x, y, z (m)")
    if not (math.isfinite(load) and load >= 0):
        raise PlanError(f"--load {load}: expected a mass >= 0 kg")
    times = waypoint_times(traj, points)
    if not np.all(np.isfinite(times)):
        raise PlanError(f"{traj.path}: waypoint times are not finite")
    K, A, n = len(times), len(robot.arms), robot.n
    q = np.full((K, A, n), np.nan)
    qd = np.zeros((K, A, n))
    qdd = np.zeros((K, A, n))
    for a, arm in enumerate(robot.arms):
        if not active[a]:
            continue
        try:
            q[:, a], qd[:, a], qdd[:, a] = joint_samples(robot, traj, times, base=arm.base)
        except IKError as e:
            raise PlanError(_ik_message(traj, arm.name, str(e))) from None
    P = traj.position(times)
    plan = Plan(name=traj.name, robot=robot, arm_names=tuple(a.name for a in robot.arms),
                active=active, times=times, q=q, qd=qd, qdd=qdd, ff=np.zeros((K, A, n)),
                ee_des=P, load=float(load), traj=traj)
    _add_load(plan, traj.acceleration(times), qbars, share)
    validate(plan, capacity=capacity)
    return plan


def _add_load(plan: Plan, pdd: np.ndarray, qbars, share: str) -> None:
    """The object's wrench, its shares, the feed-forward, and the torque each joint needs."""
    robot = plan.robot
    idx = [a for a, on in enumerate(plan.active) if on]
    K, A, n = plan.q.shape
    if plan.load > 0:
        f_e = loadshare.object_wrench(robot, plan.load, pdd)
        if qbars is None:
            qbars = [None] * len(idx)
        elif len(qbars) != len(plan.active):
            raise PlanError(f"--qbar: one weight per arm ({', '.join(plan.arm_names)})")
        else:
            qbars = [qbars[a] for a in idx]
        W = [_qbar(robot, w) for w in qbars]
        fe_arms, internal = loadshare.share(robot, f_e, [plan.q[:, a] for a in idx],
                                               [plan.qd[:, a] for a in idx],
                                               [plan.qdd[:, a] for a in idx], W, share)
        plan.f_e = f_e
        plan.f_e_arm = np.zeros((K, A, 3))
        for i, a in enumerate(idx):
            plan.f_e_arm[:, a] = fe_arms[i]
            plan.ff[:, a] = loadshare.feedforward(robot, fe_arms[i], plan.q[:, a])
        plan.internal = internal
        plan.share = share if len(idx) > 1 else "none"
    # inverse dynamics of each following arm: what its servos must deliver (law part + ff)
    est = np.zeros((K, A, n))
    for a in idx:
        for k in range(K):
            qk, qdk = plan.q[k, a], plan.qd[k, a]
            est[k, a] = robot.inverse_dynamics(qk, qdk, plan.qdd[k, a]) + plan.ff[k, a]
    plan.torque_est = est


def joint_move(robot, q_from, q_to, speed_fraction: float = 0.25, min_duration: float = 1.5,
               dwell: float = 0.5, points: int = 12, name: str = "approach") -> Plan:
    """Rest-to-rest minimum-jerk move in joint space for every arm (q_from, q_to: (A, n)),
    slow enough that no joint exceeds `speed_fraction` of its servo's speed, then a dwell.
    q_from is where the arms are measured to be: a reading just outside a soft limit (a
    potentiometer error) starts the move at the limit instead."""
    from .validate import speed_capacity
    lo = np.array([j.limits[0] for j in robot.joints])
    hi = np.array([j.limits[1] for j in robot.joints])
    q0 = np.clip(np.asarray(q_from, dtype=float), lo, hi)
    q1 = np.asarray(q_to, dtype=float)
    cap = speed_capacity(robot)
    dq = np.abs(q1 - q0)
    T = max(min_duration, float(np.max(1.875 * dq / (speed_fraction * cap[None, :]))))
    s = np.linspace(0.0, 1.0, points)
    shape = 10 * s ** 3 - 15 * s ** 4 + 6 * s ** 5
    dshape = (30 * s ** 2 - 60 * s ** 3 + 30 * s ** 4) / T
    ddshape = (60 * s - 180 * s ** 2 + 120 * s ** 3) / T ** 2
    times = np.append(s * T, T + dwell)
    q = q0[None] + np.append(shape, 1.0)[:, None, None] * (q1 - q0)[None]
    qd = np.append(dshape, 0.0)[:, None, None] * (q1 - q0)[None]
    qdd = np.append(ddshape, 0.0)[:, None, None] * (q1 - q0)[None]
    K, (A, n) = len(times), q0.shape
    ee = np.array([robot.ee_position(q[k, 0]) + np.asarray(robot.arms[0].base) for k in range(K)])
    plan = Plan(name=name, robot=robot, arm_names=tuple(a.name for a in robot.arms),
                active=tuple(True for _ in range(A)), times=times, q=q, qd=qd, qdd=qdd,
                ff=np.zeros((K, A, n)), ee_des=ee)
    validate(plan, capacity=64, check_singular=False)
    return plan


def static_feedforward(robot, plan_main: Plan, q: np.ndarray) -> np.ndarray:
    """Feed-forward holding the main plan's load statically at poses q (K, A, n)."""
    if plan_main.load <= 0:
        return np.zeros_like(q)
    idx = [a for a, on in enumerate(plan_main.active) if on]
    K = len(q)
    f_e = loadshare.object_wrench(robot, plan_main.load, np.zeros((K, 3)))
    W = [np.diag(robot.spec.control.Qbar_diag)] * len(idx)
    z = [np.zeros((K, robot.n))] * len(idx)
    method = plan_main.share if plan_main.share in loadshare.SHARES else "old"
    fe_arms, _ = loadshare.share(robot, f_e, [q[:, a] for a in idx], z, z, W, method)
    ff = np.zeros_like(q)
    for i, a in enumerate(idx):
        ff[:, a] = loadshare.feedforward(robot, fe_arms[i], q[:, a])
    return ff


# ---- the firmware's integer waypoints ---------------------------------------------------------

@dataclass(frozen=True)
class Encoded:
    t_ms: np.ndarray        # (K,) uint16
    q: np.ndarray           # (K, 6) int16, 1e-4 rad
    ff: np.ndarray          # (K, 6) int8, ff_scale N m per count
    ff_scale: float         # N m per count (0: no feed-forward)

    @property
    def count(self) -> int:
        return len(self.t_ms)

    def crc(self) -> int:
        """CRC-16/MCRF4XX over the items as the firmware stores them (SCOUT_TRAJ_ACK.crc)."""
        from pymavlink.generator.mavcrc import x25crc
        buf = bytearray()
        for k in range(self.count):
            buf += int(self.t_ms[k]).to_bytes(2, "little")
            for v in self.q[k]:
                buf += (int(v) & 0xFFFF).to_bytes(2, "little")
            for v in self.ff[k]:
                buf += (int(v) & 0xFF).to_bytes(1, "little")
        return x25crc(bytes(buf)).crc

    def decoded_q(self) -> np.ndarray:
        return self.q / Q_PER_RAD


def encode(plan: Plan, hold_q=None, ff=None) -> Encoded:
    """Times to ms, joints to 1e-4 rad, feed-forward to int8 counts of one scale."""
    t_ms = np.rint(plan.times * 1000.0).astype(np.int64)
    q = np.rint(plan.channels(hold_q) * Q_PER_RAD).astype(np.int64)
    f = (plan.ff if ff is None else ff).reshape(plan.count, -1)
    peak = float(np.max(np.abs(f))) if f.size else 0.0
    if peak > 0:
        scale = float(np.float32(peak / FF_COUNTS))
        counts = np.clip(np.rint(f / scale), -FF_COUNTS, FF_COUNTS).astype(np.int64)
    else:
        scale, counts = 0.0, np.zeros_like(q)
    return Encoded(t_ms=t_ms, q=q, ff=counts, ff_scale=scale)
