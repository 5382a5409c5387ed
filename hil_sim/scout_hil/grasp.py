"""Two (or more) arms holding one object: a closed chain modelled physically.

The object is a point mass m with its own state (position p_o, velocity v_o; world frame). Each
arm a holds it at a grasp point p_o + r_a through a stiff isotropic spring-damper (the gripper
and the object's compliance), so the load is shared however the arms' own stiffness,
sag and timing make it, not by assumption:

    F_a = K (p_o + r_a - p_a) + D (v_o - v_a)      force on end effector a (world)
    m dv_o/dt = m g - sum_a F_a

r_a is fixed at the start (the end effectors' offsets from their mean; zero for the study's
line_traj, where both end effectors meet at one point). The object starts at rest where the
springs carry its weight. Reported: the constraint force F_a per arm, its internal (squeeze)
part, and the drift |p_o + r_a - p_a| (the grasp springs' stretch: what an exact constraint
would keep at zero).

Stiffness and damping defaults: K = 2e4 N/m, D = 30 N s/m per grasp. With end-effector
effective masses down to ~0.05 kg (scout3 at its start pose) the fastest grasp modes are
~630 rad/s and ~600 1/s, i.e. 0.6 per 1 ms RK4 step, well inside RK4's stability region; the
static stretch under 0.3 kg is 74 um per grasp. A light object is a stiffer mode of its own
(sqrt(2 K / m), 2 D / m): `substeps(dt)` says how many RK4 sub-steps keep it inside the
stability region (HilSim applies it); below 1 g the object is taken as massless: it sits where
the grasp forces balance (a massless bar between the end effectors; they still cannot part).
"""

from __future__ import annotations

import numpy as np

K_GRASP = 2.0e4
D_GRASP = 30.0
MASSLESS_KG = 1e-3
STAGE_LIMIT = 1.2          # max |lambda| h per RK4 sub-step for the object's own modes


class GraspedObject:
    def __init__(self, mass: float, gravity=(0.0, 0.0, -9.81), stiffness: float = K_GRASP,
                 damping: float = D_GRASP):
        if mass < 0 or stiffness <= 0 or damping < 0:
            raise ValueError("mass >= 0, stiffness > 0, damping >= 0")
        self.m = float(mass) if mass >= MASSLESS_KG else 0.0
        self.g = np.asarray(gravity, dtype=float)
        self.K = float(stiffness)
        self.D = float(damping)
        self.n_state = 6
        self.r = None

    def substeps(self, dt: float, arms: int = 2) -> int:
        if self.m == 0.0:
            return 1
        lam = max(np.sqrt(arms * self.K / self.m), arms * self.D / self.m)
        return max(1, int(np.ceil(lam * dt / STAGE_LIMIT)))

    def _balance(self, p, v):
        """Massless object: position and velocity where sum F_a = 0."""
        return (p - self.r).mean(axis=0), v.mean(axis=0)

    def initial_state(self, plant) -> np.ndarray:
        p = plant.ee_positions()
        c = p.mean(axis=0)
        self.r = p - c
        # at rest where the springs carry the weight: sum K (p_o - c) = -m g
        po = c + self.m * self.g / (self.K * len(p))
        return np.concatenate([po, np.zeros(3)])

    def __call__(self, plant, t, kin, xo):
        po, vo = (xo[:3], xo[3:6]) if self.m > 0 else self._balance(kin.p, kin.v)
        F = self.K * (po + self.r - kin.p)
        F += self.D * (vo - kin.v)
        if self.m == 0.0:
            return np.zeros(6), F
        acc = self.g - F.sum(axis=0) / self.m
        return np.concatenate([vo, acc]), F

    # -- reporting ---------------------------------------------------------------------------
    def _pv(self, plant, q, qd):
        """End-effector positions and velocities (arms, 3) at joint state q, qd (all arms)."""
        kin = getattr(getattr(plant, "_c", None), "_kin", None)
        if kin is not None:                         # the compiled kinematics (kin.py)
            kin.q.ravel()[:] = q
            kin.qd.ravel()[:] = qd
            kin.update()
            return kin.p.copy(), kin.v.copy()
        n = plant.n
        p = plant.ee_positions(q)
        v = np.array([a.robot.jacobian(q[i * n:(i + 1) * n])[:3] @ qd[i * n:(i + 1) * n]
                      for i, a in enumerate(plant.arms)])
        return p, v

    def forces_and_drift(self, plant) -> tuple[np.ndarray, np.ndarray]:
        """F_a (arms, 3) and |p_o + r_a - p_a| per arm (m) at the plant's current state."""
        return self.forces_and_drift_at(plant, plant._x[:plant.N],
                                        plant._x[plant.npos:plant.npos + plant.N], plant.xo)

    def forces_and_drift_at(self, plant, q, qd, xo) -> tuple[np.ndarray, np.ndarray]:
        """forces_and_drift at a recorded state: joint angles and speeds q, qd of every arm,
        the object's state xo (HilSim.Record's q, qd, xo of one tick)."""
        p, v = self._pv(plant, q, qd)
        po, vo = (xo[:3], xo[3:6]) if self.m > 0 else self._balance(p, v)
        gap = po + self.r - p
        return self.K * gap + self.D * (vo - v), np.linalg.norm(gap, axis=1)

    def forces(self, plant) -> np.ndarray:
        """F_a (arms, 3) at the plant's current state."""
        return self.forces_and_drift(plant)[0]

    def drift(self, plant) -> np.ndarray:
        """|p_o + r_a - p_a| per arm, m."""
        return self.forces_and_drift(plant)[1]

    @staticmethod
    def internal(F) -> np.ndarray:
        """The squeeze: the part of the arms' forces that cancels between them (two arms):
        (F_0 - F_1) / 2 (the object's net load is F_0 + F_1)."""
        F = np.asarray(F)
        return 0.5 * (F[0] - F[1]) if len(F) == 2 else np.zeros(3)
