"""The plant: each arm's rigid-body dynamics (scout_codegen's model) driven by its servos, read by pots.

Per arm a: (M(q) + diag(J_rotor)) qdd = tau_servo - c(q, qd) - g(q) - friction(qd) + J(q)^T f_e,
with M, c = Cbar(q, qd) qd, g, friction and J from the one shared model (`scout_codegen`
Robot, one per arm so each carries its own payload) and the one integrator
(`scout_codegen.integrate.rk4_step`). `f_e` is the wrench (force, moment; base frame) a
coupling applies at each end effector; without a coupling it is zero.

A coupling (the two-arm grasp of one payload, for example) is an object with
`n_state` (states of its own, e.g. the object's position and velocity), `initial_state(plant)`
and `__call__(plant, t, q, qd, xo, J) -> (xo_dot, f_e)` with q, qd of shape (arms, n), its
state xo, the Jacobians J (arms, 6, n) and f_e of shape (arms, 6). Its state is integrated
in the same RK4 step as the arms'.

model_eval: "stage" evaluates M, Cbar, g, J at every RK4 stage (exact RK4 of the model);
"step" evaluates them once per step and holds them over it (servo torques, friction and the
velocity in c still change at every stage). Over a 1 ms step the configuration moves by at
most a few mrad, and tests/hil/test_plant.py bounds the difference; "step" is 3-4 times
cheaper, which is what lets the lockstep run faster than real time.

Joints whose servo has never been driven are held still (the arm rests in its start pose, as
on a fixture, until the firmware first pulses that servo); a servo that stops pulsing later
goes limp and its joint moves under gravity and friction.
"""

from __future__ import annotations

import numpy as np
from scout_codegen.integrate import rk4_step

from .pot import PotBank
from .servo import ServoBank

MODEL_EVAL = ("step", "stage")


class ArmPlant:
    """One arm: the shared model with this arm's payload, its base, its state."""

    def __init__(self, name: str, robot, q0, base=(0.0, 0.0, 0.0)):
        self.name = name
        self.robot = robot
        self.n = robot.n
        self.base = np.asarray(base, dtype=float)
        self.q = np.array(q0, dtype=float)
        self.qd = np.zeros(self.n)
        if self.q.shape != (self.n,):
            raise ValueError(f"q0 of arm {name!r} must have {self.n} angles")

    def ee_position(self, q=None) -> np.ndarray:
        """End-effector position in the robot frame (the arm's base offset added)."""
        return self.base + self.robot.fk(self.q if q is None else q)[:3, 3]


class Plant:
    """All arms stepped together: x = [q of every arm, then qd of every arm]; servo i drives
    arm i // n, joint i % n."""

    def __init__(self, arms: list[ArmPlant], servos: ServoBank, pots: PotBank, *,
                 coupling=None, model_eval: str = "step"):
        if model_eval not in MODEL_EVAL:
            raise ValueError(f"model_eval must be one of {MODEL_EVAL}")
        self.arms = list(arms)
        self.A = len(self.arms)
        self.n = self.arms[0].n
        if any(a.n != self.n for a in self.arms) or servos.n != self.A * self.n:
            raise ValueError("every arm needs the same joint count and one servo per joint")
        self.N = self.A * self.n
        self.servos = servos
        self.pots = pots
        self.coupling = coupling
        self.xo = np.asarray(coupling.initial_state(self), dtype=float) if coupling else np.zeros(0)
        self.model_eval = model_eval
        self.rotor = [np.diag(r) for r in servos.rotor_inertia.reshape(self.A, self.n)]
        specs = {id(a.robot.spec) for a in self.arms}
        self._friction = self.arms[0].robot.friction if len(specs) == 1 else None
        self.t = 0.0

    # -- state -----------------------------------------------------------------------------
    @property
    def q(self) -> np.ndarray:
        return np.concatenate([a.q for a in self.arms])

    @property
    def qd(self) -> np.ndarray:
        return np.concatenate([a.qd for a in self.arms])

    @property
    def x(self) -> np.ndarray:
        return np.concatenate([self.q, self.qd, self.xo])

    def _set_x(self, x) -> None:
        N = self.N
        q = x[:N].reshape(self.A, self.n)
        qd = x[N:2 * N].reshape(self.A, self.n)
        for a, qa, qda in zip(self.arms, q, qd):
            a.q = qa.copy()
            a.qd = qda.copy()
        self.xo = x[2 * N:].copy()

    def held(self) -> np.ndarray:
        return ~self.servos.ever_driven

    # -- inputs and outputs ------------------------------------------------------------------
    def command(self, pulse_us, attached) -> None:
        """Latest pulse width (us) and attached flag per servo."""
        self.servos.command(pulse_us, attached)

    def torques(self) -> np.ndarray:
        return self.servos.torque(self.q, self.qd)

    def adc_mv(self) -> np.ndarray:
        return self.pots.millivolts(self.q)

    # -- dynamics ---------------------------------------------------------------------------
    def _terms(self, q, qd, free):
        """Per arm: inverse of the free joints' mass matrix (zero rows/cols for held joints),
        Cbar, g, and J when a coupling needs it."""
        M = np.stack([a.robot.M(q[i]) + self.rotor[i] for i, a in enumerate(self.arms)])
        if free.all():
            Minv = np.linalg.inv(M)
        else:
            Minv = np.zeros_like(M)
            for i, f in enumerate(free):
                if f.any():
                    Minv[i][np.ix_(f, f)] = np.linalg.inv(M[i][np.ix_(f, f)])
        Cb = np.stack([a.robot.C(q[i], qd[i]) for i, a in enumerate(self.arms)])
        g = np.stack([a.robot.g(q[i]) for i, a in enumerate(self.arms)])
        J = np.stack([a.robot.jacobian(q[i]) for i, a in enumerate(self.arms)]) \
            if self.coupling else None
        return Minv, Cb, g, J

    def _friction_of(self, qd):
        if self._friction is not None:
            return self._friction(qd)
        return np.stack([a.robot.friction(v) for a, v in zip(self.arms, qd)])

    def step(self, dt: float, substeps: int = 1) -> None:
        A, n, N = self.A, self.n, self.N
        free = ~self.held().reshape(A, n)
        freef = free.ravel().astype(float)
        x = self.x
        x[N:2 * N] *= freef               # held joints do not move
        h = dt / substeps
        for _ in range(substeps):
            frozen = self._terms(x[:N].reshape(A, n), x[N:2 * N].reshape(A, n), free) \
                if self.model_eval == "step" else None

            def f(t, x):
                q, qd = x[:N], x[N:2 * N]
                q2, qd2 = q.reshape(A, n), qd.reshape(A, n)
                Minv, Cb, g, J = frozen or self._terms(q2, qd2, free)
                rhs = self.servos.torque(q, qd).reshape(A, n) - g - self._friction_of(qd2) \
                    - (Cb @ qd2[:, :, None])[:, :, 0]
                xo_dot = ()
                if self.coupling:
                    xo_dot, fe = self.coupling(self, t, q2, qd2, x[2 * N:], J)
                    rhs = rhs + (J.transpose(0, 2, 1) @ np.asarray(fe)[:, :, None])[:, :, 0]
                qdd = Minv @ rhs[:, :, None]
                return np.concatenate([qd * freef, qdd.ravel(), xo_dot])

            x = rk4_step(f, self.t, x, h)
            self.t += h
        self._set_x(x)
