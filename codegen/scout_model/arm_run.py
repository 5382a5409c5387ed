"""One arm's record of an ideal-torque closed-loop run (multiarm.simulate_arms fills it): states,
commands, actuator bounds, end-effector path, and the figures the studies read off it."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class ArmRun:
    robot: str
    traj: str
    law: str
    payload: float
    dt: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    q_des: np.ndarray
    u: np.ndarray            # commanded (before clipping)
    u_lo: np.ndarray
    u_hi: np.ndarray
    ee: np.ndarray
    ee_des: np.ndarray
    extra: dict = field(default_factory=dict)

    @property
    def ee_error(self) -> np.ndarray:
        return np.linalg.norm(self.ee - self.ee_des, axis=1)

    @property
    def peak_error(self) -> float:
        return float(self.ee_error.max())

    @property
    def peak_input_norm(self) -> float:
        return float(np.linalg.norm(self.u, axis=1).max())

    @property
    def margin(self) -> np.ndarray:
        """Distance of each command to its nearer bound (N m); negative = outside."""
        return np.minimum(self.u_hi - self.u, self.u - self.u_lo)

    @property
    def min_margin(self) -> tuple[float, float, int]:
        m = self.margin
        k, j = np.unravel_index(np.argmin(m), m.shape)
        return float(m[k, j]), float(self.t[k]), int(j)

    @property
    def within_bounds(self) -> bool:
        return self.min_margin[0] >= 0.0
