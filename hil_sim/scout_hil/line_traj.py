"""The study's line trajectory as the simulated experiments use it: the robot loaded once per
name, line_traj's start pose (the study's stated q(0)) and its waypoints as the firmware takes
them (t in ms, angles in 1e-4 rad), IK per arm from its own base."""
from __future__ import annotations

import functools

import numpy as np
from scout_model import load_robot
from scout_model.ik import joint_samples
from scout_model.trajectory import load_trajectory

N_POINTS = 20

_ROBOTS: dict = {}


def robot_of(name="scout3"):
    if name not in _ROBOTS:
        _ROBOTS[name] = load_robot(name)
    return _ROBOTS[name]


@functools.lru_cache(maxsize=None)
def line_traj():
    return load_trajectory("line_traj")


def start_pose(robot=None) -> np.ndarray:
    """Every arm's joints at line_traj's start (the study's stated q(0)), (arms, n)."""
    return _start_pose(robot or robot_of()).copy()


@functools.lru_cache(maxsize=None)
def _start_pose(robot) -> np.ndarray:
    tr = line_traj()
    return np.array([joint_samples(robot, tr, [0.0], base=a.base)[0][0] for a in robot.arms])


def line_waypoints(robot=None, points: int = N_POINTS, active=(True, True)):
    """[(t_ms, q[6] 1e-4 rad, ff[6])]: line_traj sampled at `points` instants over 3 s, IK per
    arm (its base); arms not active hold their start pose."""
    return list(_line_waypoints(robot or robot_of(), points, tuple(active)))


@functools.lru_cache(maxsize=None)
def _line_waypoints(robot, points, active):
    tr = line_traj()
    times = tr.times(points)
    qs = []
    for a, on in zip(robot.arms, active):
        q = joint_samples(robot, tr, times, base=a.base)[0]
        qs.append(q if on else np.repeat(q[:1], len(times), axis=0))
    Q = np.concatenate(qs, axis=1)
    return tuple((int(round(t * 1000)), tuple(int(round(v * 1e4)) for v in Q[k]), (0,) * Q.shape[1])
                 for k, t in enumerate(times))
