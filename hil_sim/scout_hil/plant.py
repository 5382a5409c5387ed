"""The plant: each arm's rigid-body dynamics (scout_codegen's model) driven by its servos, read by pots.

Rigid joints, per arm a (state [q; qd]):
    M(q) qdd = tau_servo(q, qd) + tau_stop(q, qd) + J(q)^T f_a - c(q, qd) - g(q) - b(qd)
Flexible joints (`flexible=True`, the description's [flexible] section; state [q; th; qd; thd]):
the servo drives a rotor th of inertia J_r through its own loop (its feedback is on th, the
servo's output shaft) and a spring k (th - q) drives the link, on which the external pot sits:
    M(q) qdd = k (th - q) + tau_stop + J^T f_a - c - g - b(qd),   J_r thdd = tau_servo(th, thd) - k (th - q)

M, c, g, b (friction, the model's hard sign) and the payload come from the one shared model:
`scout_model.compiled.compiled_dynamics(robot).accel*` (the model printed as C) by default
(model_eval="compiled"), or the numpy model evaluated at every RK4 stage (model_eval="stage",
the reference the tests compare against). Integration: `scout_model.integrate.rk4_step`,
the one integrator, every quantity re-evaluated at every stage.

Joint hard stops: each joint meets a stiff spring-damper (k_stop, d_stop) outside
[stop_lo, stop_hi] (default: the servo's 180 degrees of travel widened by `stop_margin`; the
description gives no mechanical stops, so this is an assumption of the plant, stated in the
simulator's documentation).

A coupling (the two-arm grasp of one object, grasp.py) has `n_state` states of its own
(integrated in the same RK4 step), `initial_state(plant)`, and `__call__(plant, t, kin, xo)`
-> (xo_dot, F) where `kin` holds every arm's end-effector position `p`, velocity `v` (arms, 3,
world frame) and position Jacobian `J` (arms, 3, n) at the stage's state, and F (arms, 3) is
the force the coupling applies at each end effector (world frame).

An arm whose servos have not all been driven yet is held still (it rests in its start pose, as
on a fixture, until the firmware pulses every servo of it); a servo that stops pulsing later goes
limp and its joint moves under gravity and friction.
"""

from __future__ import annotations

import numpy as np
from scout_model.integrate import rk4_step

from .compiled_plant import CompiledPlant
from .pot import PotBank
from .servo import ServoBank

MODEL_EVAL = ("compiled", "stage")
STOP_MARGIN = 0.1          # rad beyond the servo's travel: ASSUMED (no description field)
K_STOP = 200.0             # N m/rad
D_STOP = 0.5               # N m s/rad (only while in contact)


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


class _NumpyKin:
    """Reference kinematics (the numpy model), same interface as kin.Kinematics."""

    def __init__(self, arms):
        self.arms = arms
        A, n = len(arms), arms[0].n
        self.q, self.qd = np.zeros((A, n)), np.zeros((A, n))
        self.p, self.v, self.J = np.zeros((A, 3)), np.zeros((A, 3)), np.zeros((A, 3, n))

    def update(self):
        for i, a in enumerate(self.arms):
            self.p[i] = a.base + a.robot.fk(self.q[i])[:3, 3]
            self.J[i] = a.robot.jacobian(self.q[i])[:3]
            self.v[i] = self.J[i] @ self.qd[i]


class Plant:
    """All arms stepped together. Rigid: x = [q of every arm, qd of every arm, coupling];
    flexible: x = [q, th, qd, thd (each over every arm), coupling]. Servo i drives arm i // n,
    joint i % n."""

    def __init__(self, arms: list[ArmPlant], servos: ServoBank, pots: PotBank, *,
                 coupling=None, model_eval: str = "compiled", flexible: bool = False,
                 stops=None, stop_margin: float = STOP_MARGIN, k_stop: float = K_STOP,
                 d_stop: float = D_STOP):
        if model_eval not in MODEL_EVAL:
            raise ValueError(f"model_eval must be one of {MODEL_EVAL}")
        self.arms = list(arms)
        self.A = len(self.arms)
        self.n = self.arms[0].n
        if any(a.n != self.n for a in self.arms) or servos.n != self.A * self.n:
            raise ValueError("every arm needs the same joint count and one servo per joint")
        A, n = self.A, self.n
        self.N = N = A * n
        self.servos = servos
        self.pots = pots
        self.coupling = coupling
        self.model_eval = model_eval
        robot0 = self.arms[0].robot
        self.flexible = bool(flexible)
        if self.flexible:
            fl = robot0.flexible
            if fl is None:
                raise ValueError(f"robot {robot0.name!r} has no [flexible] section "
                                 "(use e.g. scout3_flex)")
            self.k_flex = np.tile(np.asarray(fl.stiffness, dtype=float), A)
            self.j_rotor = np.tile(np.asarray(fl.rotor_inertia, dtype=float), A)
        self.rotor = servos.rotor_inertia.reshape(A, n)
        if model_eval == "compiled" and np.any(self.rotor):
            raise ValueError("the compiled model has no servo rotor inertia: use model_eval='stage' "
                             "(or flexible joints, where the rotor is a state of its own)")
        # hard stops
        if stops is None:
            lo = np.array([min(p.angle_at_min, p.angle_at_max) for p in servos.params]) - stop_margin
            hi = np.array([max(p.angle_at_min, p.angle_at_max) for p in servos.params]) + stop_margin
        else:
            lo, hi = (np.tile(np.asarray(s, dtype=float), A) if np.size(s) == n
                      else np.asarray(s, dtype=float) for s in stops)
        self.stop_lo, self.stop_hi = lo, hi
        self.k_stop, self.d_stop = float(k_stop), float(d_stop)
        self.payloads = np.ascontiguousarray([a.robot.payload for a in self.arms], dtype=float)
        # state
        self.npos = 2 * N if self.flexible else N           # positions: q (and th)
        self.nx_arm = 2 * self.npos
        q0 = np.concatenate([a.q for a in self.arms])
        pos = np.concatenate([q0, q0]) if self.flexible else q0
        if self.flexible:
            # rotor preloaded so that the springs carry the start pose's gravity: no jolt
            g = np.concatenate([a.robot.g(a.q) for a in self.arms])
            pos[N:] += g / self.k_flex
        self._x = np.concatenate([pos, np.zeros(self.npos)])
        self.xo = np.zeros(0)
        # dynamics back ends
        self.kin = None
        self._free = None
        self._all_driven = False
        self._none_held = np.zeros(N, dtype=bool)
        if model_eval == "stage" and coupling is not None:
            self.kin = _NumpyKin(self.arms)
        if coupling is not None:
            self.xo = np.asarray(coupling.initial_state(self), dtype=float)
        self._c = CompiledPlant(self, robot0) if model_eval == "compiled" else None
        self.F = np.zeros((A, 3))          # last coupling force per end effector (world)
        self.t = 0.0
        self._sync()

    # -- state -----------------------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        return np.concatenate([self._x, self.xo])

    @property
    def q(self) -> np.ndarray:
        return self._x[:self.N].copy()

    @property
    def qd(self) -> np.ndarray:
        return self._x[self.npos:self.npos + self.N].copy()

    @property
    def theta(self) -> np.ndarray:
        """The servos' output shafts: the rotor angles (flexible) or the joints (rigid)."""
        return self._x[self.N:2 * self.N].copy() if self.flexible else self.q

    @property
    def theta_d(self) -> np.ndarray:
        return self._x[self.npos + self.N:].copy() if self.flexible else self.qd

    def _sync(self) -> None:
        """Each ArmPlant's q, qd: views into the state (rk4_step returns a new array per step)."""
        q, qd = self._x[:self.N], self._x[self.npos:self.npos + self.N]
        n = self.n
        for i, a in enumerate(self.arms):
            a.q = q[i * n:(i + 1) * n]
            a.qd = qd[i * n:(i + 1) * n]

    def _set_x(self, x) -> None:
        self._x = x[:self.nx_arm]
        self.xo = x[self.nx_arm:]
        self._sync()

    def held(self) -> np.ndarray:
        """Per servo: its arm is held (not every servo of the arm driven yet)."""
        if self._all_driven:
            return self._none_held
        d = self.servos.ever_driven.reshape(self.A, self.n).all(axis=1)
        self._all_driven = bool(d.all())
        return np.repeat(~d, self.n)

    def ee_positions(self, q=None) -> np.ndarray:
        q = self.q if q is None else np.asarray(q)
        return np.array([a.base + a.robot.fk(q[i * self.n:(i + 1) * self.n])[:3, 3]
                         for i, a in enumerate(self.arms)])

    # -- inputs and outputs ------------------------------------------------------------------
    def command(self, pulse_us, attached) -> None:
        """Latest pulse width (us) and attached flag per servo."""
        self.servos.command(pulse_us, attached)

    def torques(self) -> np.ndarray:
        """The servos' shaft torques now."""
        return self.servos.torque(self.theta, self.theta_d)

    def adc_mv(self) -> np.ndarray:
        return self.pots.millivolts(self._x[:self.N])

    # -- dynamics ---------------------------------------------------------------------------
    def _stop_torque(self, q, qd) -> np.ndarray | None:
        lo = self.stop_lo - q
        hi = q - self.stop_hi
        if lo.max() <= 0.0 and hi.max() <= 0.0:
            return None
        pen = np.maximum(lo, 0.0) - np.maximum(hi, 0.0)       # + below lo, - above hi
        return self.k_stop * pen - self.d_stop * qd * (pen != 0.0)

    def _accel_numpy(self, q, qd, tau) -> np.ndarray:
        A, n = self.A, self.n
        out = np.empty(self.N)
        for i, a in enumerate(self.arms):
            s = slice(i * n, (i + 1) * n)
            r = a.robot
            rhs = tau[s] - r.c(q[s], qd[s]) - r.g(q[s]) - r.friction(qd[s])
            out[s] = np.linalg.solve(r.M(q[s]) + np.diag(self.rotor[i]), rhs)
        return out

    def _rhs(self, t, x) -> np.ndarray:
        """The numpy reference of plant_rhs.c."""
        N, npos = self.N, self.npos
        q = x[:N]
        qd = x[npos:npos + N]
        if self.flexible:
            th, thd = x[N:2 * N], x[npos + N:2 * npos]
            spring = self.k_flex * (th - q)
            tau = spring.copy()
            tau_servo = self.servos.torque(th, thd)
        else:
            tau = self.servos.torque(q, qd)
        stop = self._stop_torque(q, qd)
        if stop is not None:
            tau += stop
        xo_dot = ()
        if self.coupling is not None:
            k = self.kin
            k.q.ravel()[:] = q
            k.qd.ravel()[:] = qd
            k.update()
            xo_dot, F = self.coupling(self, t, k, x[self.nx_arm:])
            tau += (F[:, None, :] @ k.J).ravel()
            self.F = F
        qdd = self._accel_numpy(q, qd, tau)
        out = np.empty(len(x))
        free = self._free
        if self.flexible:
            out[:N] = qd
            out[N:2 * N] = thd
            out[npos:npos + N] = qdd
            out[npos + N:2 * npos] = (tau_servo - spring) / self.j_rotor
            if free is not None:
                out[:2 * npos] *= free
        else:
            out[:N] = qd
            out[N:2 * N] = qdd
            if free is not None:
                out[:2 * N] *= free
        if len(xo_dot):
            out[self.nx_arm:] = xo_dot
        return out

    def step(self, dt: float, substeps: int = 1) -> None:
        if self._c is not None:
            self._c.step(self, dt, substeps)
            return
        held = self.held()
        x = self.x
        if not self._all_driven and held.any():
            fr = (~held).astype(float)
            self._free = np.tile(fr, 4 if self.flexible else 2)
            x[:self.nx_arm] *= np.concatenate([np.ones(self.npos), self._free[self.npos:]])
        else:
            self._free = None
        h = dt / substeps
        for _ in range(substeps):
            x = rk4_step(self._rhs, self.t, x, h)
            self.t += h
        self._set_x(x)
