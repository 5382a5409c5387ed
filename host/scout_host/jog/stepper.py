"""A Cartesian jog step -> the planner's IK -> a checked joint setpoint, or a refusal naming the
limit.

One `Stepper` owns the setpoint of the jogged arm(s): the end-effector position(s) in the world
frame and the joint angles that reach them. `advance(delta)` moves every jogged end effector by
the same world-frame delta; the joints come from the planner's IK (scout_model.ik.joint_samples,
through a one-point trajectory, so the branch choice and the singular-Jacobian test are the
planner's own). A step is refused, leaving the setpoint where it was, when any jogged arm would
leave the workspace: out of reach (the IK says how far), a joint past its soft limit (the
firmware's Q_MIN / Q_MAX when known, else the description's), or too close to a singularity
(the planner's COND_MAX). A step too fast for a servo is not refused but shortened: the jog slows
where the arm's Jacobian makes small Cartesian steps large joint steps.
"""
from __future__ import annotations

import numpy as np

from ..link.contract import CHANNELS, firmware_soft_limits
from ..plan import COND_MAX, speed_capacity

SPEED_FRACTION = 0.5        # of each servo's speed: headroom for the servo's own lag


class JogRefused(ValueError):
    """A step would leave the workspace; the message names the arm and the limit."""


class _PointTraj:
    """The trajectory interface joint_samples reads, for one point at rest."""

    dim = 3

    def __init__(self, p):
        self.p = np.asarray(p, dtype=float).reshape(1, 3)
        self.name = "jog"

    def position(self, times):
        return np.repeat(self.p, len(times), axis=0)

    def velocity(self, times):
        return np.zeros((len(times), 3))

    acceleration = velocity


def ik(robot, arm_index: int, p_world) -> np.ndarray:
    """The planner's IK for one arm at a world-frame point (IKError when out of reach)."""
    from scout_model.ik import joint_samples
    return joint_samples(robot, _PointTraj(p_world), [0.0], base=robot.arms[arm_index].base)[0][0]


def fk(robot, arm_index: int, q) -> np.ndarray:
    return np.asarray(robot.ee_position(np.asarray(q, dtype=float)), dtype=float) + \
        np.asarray(robot.arms[arm_index].base, dtype=float)


def soft_limits(robot, prm: dict | None = None):
    """(A, n) lower and upper joint limits with their names: the firmware's parameters where
    given (calibration may have moved them), else the description's."""
    A, n = len(robot.arms), robot.n
    lo, hi = np.zeros((A, n)), np.zeros((A, n))
    names = {}
    fw = firmware_soft_limits(prm)
    for a in range(A):
        for j, joint in enumerate(robot.joints):
            lim = fw[a * n + j]
            lo[a, j], hi[a, j] = joint.limits
            src = "soft limit"
            if lim.known:
                lo[a, j] = max(lo[a, j], lim.lo)
                hi[a, j] = min(hi[a, j], lim.hi)
                src = "firmware soft limit"
            names[a, j] = (f"{src} {lim.lo_name} = {lo[a, j]:g} rad",
                           f"{src} {lim.hi_name} = {hi[a, j]:g} rad")
    return lo, hi, names


class Stepper:
    """q_all: (A, n) the pose every arm starts from (measured); active: which arms jog.
    period_s: the time one setpoint step takes (the servo-speed bound applies over it)."""

    def __init__(self, robot, q_all, active, period_s: float, prm: dict | None = None):
        from scout_model.ik import IKError
        self.robot = robot
        self.active = tuple(bool(x) for x in active)
        self.period = float(period_s)
        self.lo, self.hi, self.limit_names = soft_limits(robot, prm)
        self.q = np.clip(np.asarray(q_all, dtype=float).copy(), self.lo, self.hi)
        self.cap = SPEED_FRACTION * speed_capacity(robot)
        self.p = np.array([fk(robot, a, self.q[a]) for a in range(len(robot.arms))])
        for a, on in enumerate(self.active):
            if not on:
                continue
            try:
                q_ik = ik(robot, a, self.p[a])
            except IKError as e:
                raise JogRefused(f"{robot.arms[a].name} arm: its measured pose is not one the IK "
                                 f"reaches ({e})") from None
            if np.max(np.abs(q_ik - self.q[a])) > 0.02:
                raise JogRefused(f"{robot.arms[a].name} arm: measured pose "
                                 f"{np.round(self.q[a], 3).tolist()} rad is on another IK branch "
                                 f"than the planner's ({np.round(q_ik, 3).tolist()}); move it "
                                 "near the start pose first (scout-host run line_traj)")

    @property
    def arm_names(self):
        return [a.name for a in self.robot.arms]

    def channels(self) -> np.ndarray:
        """The setpoint as the firmware's six joint targets (rad)."""
        return self.q.reshape(-1).copy()

    def try_step(self, delta) -> tuple[np.ndarray, np.ndarray]:
        """New (p, q) of every arm for a world-frame delta of the jogged end effectors, checked
        against the workspace (JogRefused naming the first limit hit); nothing changes here."""
        from scout_model.ik import IKError
        delta = np.asarray(delta, dtype=float)
        p, q = self.p.copy(), self.q.copy()
        for a, on in enumerate(self.active):
            if not on:
                continue
            name = self.arm_names[a]
            target = self.p[a] + delta
            where = f"{name} arm to ({target[0]:.3f}, {target[1]:.3f}, {target[2]:.3f}) m"
            try:
                qa = ik(self.robot, a, target)
            except IKError as e:
                raise JogRefused(f"{where}: {_ik_reason(str(e))}") from None
            for j, joint in enumerate(self.robot.joints):
                if qa[j] < self.lo[a, j] or qa[j] > self.hi[a, j]:
                    which = self.limit_names[a, j][0 if qa[j] < self.lo[a, j] else 1]
                    raise JogRefused(f"{where}: joint {CHANNELS[a * self.robot.n + j]} "
                                     f"({joint.name}) would be {qa[j]:.4f} rad, beyond its {which}")
            c = np.linalg.cond(self.robot.jacobian(qa)[:3])
            if not c <= COND_MAX:
                raise JogRefused(f"{where}: too close to a singularity (Jacobian condition number "
                                 f"{c:.0f} > {COND_MAX:.0f}: arm stretched, folded or over its base)")
            p[a], q[a] = target, qa
        return p, q

    def joint_speed_ratio(self, q_new) -> float:
        """max over joints of |dq| / (period * allowed speed): above 1 the step is too fast."""
        dq = np.abs(np.asarray(q_new) - self.q)[list(np.flatnonzero(self.active))]
        return float(np.max(dq / (self.period * self.cap[None, :]))) if dq.size else 0.0

    def advance(self, delta) -> np.ndarray:
        """Take the step (shortened while a servo would be too fast); returns the delta taken.
        JogRefused (the setpoint unchanged) when the step leaves the workspace."""
        delta = np.asarray(delta, dtype=float)
        for _ in range(6):
            p, q = self.try_step(delta)
            r = self.joint_speed_ratio(q)
            if r <= 1.0:
                self.p, self.q = p, q
                return delta
            delta = delta * (0.95 / r)
        raise JogRefused(f"a step of {1e3 * np.linalg.norm(delta):.2f} mm still needs more than "
                         f"{SPEED_FRACTION:.0%} of a servo's speed in {self.period * 1e3:.0f} ms "
                         "(too close to a singularity)")


def _ik_reason(msg: str) -> str:
    """The IK's own reason without the trajectory prefix joint_samples adds."""
    if "out of reach: " in msg:
        return "out of reach: " + msg.split("out of reach: ", 1)[1]
    return msg.split("s: ", 1)[-1]
