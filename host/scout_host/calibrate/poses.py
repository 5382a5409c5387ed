"""Where the calibration moves the arms: the held poses (gravity torques of both signs at
joints 2 and 3, above the table, each arm on its own side) and the slews for the damping."""
from __future__ import annotations

import numpy as np

from ..errors import UserError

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
    from ..plan import Plan, speed_capacity, validate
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


