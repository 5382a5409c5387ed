"""Closed loop of m arms carrying one object: the simulator every study runs (and simulate.py's
single arm is its m = 1 case).

Plant: each arm is the one model (Robot.dynamics, rigid or flexible) driven by ideal torque
actuators clipped to the DC-motor line (scout.md), plus the object's share J_i^T f_e,i. The
object is not integrated: its wrench comes from the DESIRED object motion (the task trajectory,
control.md eq. 1) and is shared by the optimal load distribution at the desired arm states
(cooperative.distribute); the plant feels the same share the law compensates. This is the
study's model: each arm is simulated with its share, which is why it reports a separate error
per arm. A closed-chain plant (grasp constraint forces) is not modelled.
Control, per step of `dt` (the control period; RK4, integrate.py, over the same dt, input held):
  independent: per arm u_i = -G_i(x_i) (x_i - x_des,i) + u_add,i (laws.Law.control, eq. 53);
  uniform: one Riccati equation for the stacked state [positions of all arms; velocities of all
  arms] (eqs 26-31), the same u_add,i. Both give the same result (the uniform gain is the
  permuted block diagonal); the uniform one costs more.
`gain_period` > dt holds each gain over several steps (the input is still recomputed every step
from the current error). Flexible joints: the desired rotor angle is theta_des = q_des +
k^-1 (h - J^T f_e,i), the spring deflection that carries the desired link torque; its rate is
the sampled derivative of that.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.linalg import block_diag

from .arm_run import ArmRun
from .cooperative import RigidObject, distribute, embed_wrench, object_wrench, task_rows
from .ik import joint_samples
from .integrate import rk4_step
from .laws import Law, make_law, weights
from .riccati import exact_sdre_gain
from .sdc import sdc, sdc_uniform, u_add


# --- desired motion ---------------------------------------------------------------------------

def arm_trajectory(traj, angle_offset: float = 0.0):
    """The trajectory one gripper follows: the object's, with its angle (last axis) offset, e.g.
    pi for the planar right arm that holds the object from the other side."""
    if angle_offset == 0.0:
        return traj
    import sympy as sp
    pos = list(traj.pos_expr)
    pos[-1] = pos[-1] + sp.nsimplify(angle_offset, [sp.pi])
    return replace(traj, pos_expr=tuple(pos))


@dataclass
class ArmPlan:
    robot: object
    base: np.ndarray
    q: np.ndarray            # (K, n) desired joints at the sample times
    qd: np.ndarray
    qdd: np.ndarray
    x_des: np.ndarray | None = None   # (K, nx) desired state (set once the shares are known)


def plan_arm(robot, traj, times, base, q0=None, ik_task="position", angle_offset=0.0) -> ArmPlan:
    tr = arm_trajectory(traj, angle_offset)
    q, qd, qdd = joint_samples(robot, tr, times, base=base, q0=q0, task=ik_task)
    return ArmPlan(robot=robot, base=np.asarray(base, float), q=q, qd=qd, qdd=qdd)


def object_motion(traj, times, ik_task):
    """acc (K, 3), omega (K, 3), omegad (K, 3) of the object's reference point, world frame."""
    V, A = traj.velocity(times), traj.acceleration(times)
    K = len(times)
    acc, w, wd = np.zeros((K, 3)), np.zeros((K, 3)), np.zeros((K, 3))
    if ik_task == "planar":
        acc[:, :2] = A[:, :2]
        w[:, 2], wd[:, 2] = V[:, 2], A[:, 2]
    else:
        acc[:, :] = A[:, :3]
    return acc, w, wd


@dataclass
class Loads:
    task: str
    total: np.ndarray        # (K, d) the object's wrench f_e
    shares: np.ndarray       # (K, m, d) f_e,i
    internal: np.ndarray     # (K, m, d) f_e,i - f_e / m
    u_ff: np.ndarray | None  # (K, sum n) OLD torques (None for an equal split)

    def wrench6(self, k: int, i: int) -> np.ndarray:
        return embed_wrench(self.shares[k, i], self.task)

    @property
    def squeeze(self) -> np.ndarray:
        """(K,) the largest internal force magnitude over the arms (force part, N)."""
        nf = 2 if self.task == "planar" else 3
        return np.linalg.norm(self.internal[:, :, :nf], axis=2).max(axis=1)


def _rotor_term(robot, qdd):
    fl = robot.flexible
    return 0.0 if fl is None else np.asarray(fl.rotor_inertia) * qdd


def compute_loads(plans, traj, times, obj: RigidObject, load_task: str, ik_task: str,
                  Qbars=None, share: str = "old") -> Loads:
    """Object wrench and its shares at every sample, from the desired motion (see module doc).
    For flexible joints h_i adds the rotor's J_m qdd_des (the rotor follows the link
    quasi-statically), since OLD weighs the motor torque."""
    if share not in ("old", "equal"):
        raise ValueError(f"unknown load share {share!r} (old | equal)")
    rows = task_rows(load_task)
    m, K = len(plans), len(times)
    gravity = np.asarray(plans[0].robot.spec.gravity, float)
    acc, w, wd = object_motion(traj, times, ik_task)
    d = len(rows)
    total = np.array([object_wrench(obj, load_task, gravity, acc[k], w[k], wd[k]) for k in range(K)])
    if Qbars is None:
        Qbars = [np.asarray(p.robot.spec.control.Qbar_diag) for p in plans]
    shares, internal = np.zeros((K, m, d)), np.zeros((K, m, d))
    u_ff = np.zeros((K, sum(p.robot.n for p in plans))) if share == "old" else None
    for k in range(K):
        if share == "equal":
            shares[k] = total[k] / m
            continue
        Js = [p.robot.jacobian(p.q[k])[rows] for p in plans]
        hs = [p.robot.inverse_dynamics(p.q[k], p.qd[k], p.qdd[k]) + _rotor_term(p.robot, p.qdd[k])
              for p in plans]
        sh = distribute(Js, hs, total[k], Qbars)
        shares[k], internal[k] = sh.f_e, sh.internal
        u_ff[k] = np.concatenate(sh.u)
    return Loads(task=load_task, total=total, shares=shares, internal=internal, u_ff=u_ff)


def desired_states(plan: ArmPlan, loads: Loads | None, i: int, dt: float,
                   flex_reference: str = "deflection") -> np.ndarray:
    """x_des at every sample. Flexible joints: flex_reference 'deflection' (theta_des carries
    the spring deflection of the desired link torque, see the module doc) or 'link' (theta_des =
    q_des: the rotor is asked to follow the link's angle, the spring's deflection left to
    the feedback)."""
    r = plan.robot
    if r.flexible is None:
        return np.hstack([plan.q, plan.qd])
    if flex_reference == "link":
        return np.hstack([plan.q, plan.q, plan.qd, plan.qd])
    if flex_reference != "deflection":
        raise ValueError(f"unknown flex_reference {flex_reference!r} (deflection | link)")
    k_s = np.asarray(r.flexible.stiffness)
    tau = np.array([r.inverse_dynamics(plan.q[k], plan.qd[k], plan.qdd[k])
                    - (0.0 if loads is None else r.jacobian(plan.q[k]).T @ loads.wrench6(k, i))
                    for k in range(len(plan.q))])
    th = plan.q + tau / k_s
    thd = np.gradient(th, dt, axis=0) if len(th) > 1 else np.zeros_like(th)
    return np.hstack([plan.q, th, plan.qd, thd])


# --- laws ------------------------------------------------------------------------------------

class HeldGain(Law):
    """A law whose gain is recomputed only every `every` calls (a lower gain update rate)."""

    def __init__(self, inner: Law, every: int):
        self.inner, self.every = inner, max(1, int(every))
        self.robot, self.Q, self.R, self.n, self.nx = inner.robot, inner.Q, inner.R, inner.n, inner.nx
        self.name = inner.name if self.every == 1 else f"{inner.name}/{self.every}"
        self._k, self._G = 0, None

    def gain(self, x):
        if self._k % self.every == 0:
            self._G = self.inner.gain(x)
        self._k += 1
        return self._G


class OptimalSDCLaw(Law):
    """Exact SDRE on the "optimal" SDC form (eqs 44-46): u_add, object share included, moves
    into A, so u = -G(x) (x - x_des) with no separate input term: the input starts from zero
    (with a jump once an error builds up). column None: Omega = diag(u_add_j / q_j)
    (sdc.sdc_rigid(optimal=True), singular where a q_j crosses zero); column j: all of u_add
    in the column of joint j, u_add / q_j (for paths on which some other joint crosses zero)."""

    def __init__(self, robot, Q=None, R=None, column: int | None = None):
        super().__init__(robot, Q, R)
        self.column = column
        self.name = "exact-optimal" if column is None else f"exact-optimal(col q{column + 1})"

    def gain_at(self, x, f_e=None, qd_coulomb=None):
        if self.column is None:
            A, B, _ = sdc(self.robot, x, f_e=f_e, optimal=True, qd_coulomb=qd_coulomb)
        else:
            A, B, ua = sdc(self.robot, x, f_e=f_e, qd_coulomb=qd_coulomb)
            n, j = self.n, self.column
            A = A.copy()
            A[n:, j] -= B[n:] @ ua / x[j]
        return exact_sdre_gain(A, B, self.Q, self.R)

    def gain(self, x):
        return self.gain_at(x)

    def control(self, x, x_des, f_e=None):
        x, x_des = np.asarray(x, float), np.asarray(x_des, float)
        qd_des = x_des[self.n:2 * self.n]
        return -self.gain_at(x, f_e, qd_des) @ (x - x_des)


def optimal_column(q_path, clearance: float = 0.05) -> int | None:
    """None when no joint's desired angle comes within `clearance` rad of zero (the diagonal
    form is defined along the whole path), else the joint farthest from zero throughout."""
    low = np.abs(np.asarray(q_path, float)).min(axis=0)
    return None if low.min() > clearance else int(np.argmax(low))


def build_law(robot, name: str, x_expansion=None, q_path=None) -> Law:
    """A law by name for one arm: make_law's names, PSA expanded at `x_expansion` (a state), and
    'exact-optimal' (OptimalSDCLaw; its column chosen from the desired path q_path)."""
    if name == "exact-optimal":
        return OptimalSDCLaw(robot, column=None if q_path is None else optimal_column(q_path))
    if name.startswith("psa") and name[3:].isdigit():
        return make_law(robot, name, expansion=x_expansion)
    return make_law(robot, name)


class UniformSDRE:
    """One Riccati equation for all arms (eqs 26-31): stacked state [positions; velocities]."""
    name = "exact-uniform"

    def __init__(self, robots):
        self.robots = robots
        self.nxs = [r.nx for r in robots]
        off = np.concatenate([[0], np.cumsum(self.nxs)])
        half = [nx // 2 for nx in self.nxs]
        self.idx = np.array([off[i] + j for i in range(len(robots)) for j in range(half[i])]
                            + [off[i] + half[i] + j for i in range(len(robots)) for j in range(half[i])])
        Qs, Rs = zip(*(weights(r) for r in robots))
        self.Q = block_diag(*Qs)[np.ix_(self.idx, self.idx)]
        self.R = block_diag(*Rs)
        self.rigid = all(r.flexible is None for r in robots)

    def system(self, xs):
        if self.rigid:
            A, B, _ = sdc_uniform(self.robots, xs)
            return A, B
        parts = [sdc(r, x) for r, x in zip(self.robots, xs)]
        A = block_diag(*[p[0] for p in parts])[np.ix_(self.idx, self.idx)]
        B = block_diag(*[p[1] for p in parts])[self.idx]
        return A, B

    def gain(self, xs):
        A, B = self.system(xs)
        return exact_sdre_gain(A, B, self.Q, self.R)

    def control(self, G, xs, xdes, f_es):
        e = (np.concatenate(xs) - np.concatenate(xdes))[self.idx]
        u = -G @ e
        out, j = [], 0
        for r, x, xd, fe in zip(self.robots, xs, xdes, f_es):
            n = r.n
            qd_des = xd[n:2 * n] if r.flexible is None else xd[2 * n:3 * n]
            out.append(u[j:j + n] + u_add(r, x, fe, qd_coulomb=qd_des))
            j += n
        return out


# --- the loop --------------------------------------------------------------------------------

@dataclass
class MultiRun:
    arms: list               # simulate.ArmRun per arm
    loads: Loads | None
    structure: str
    law: str
    object_mass: float
    gain_seconds: float      # wall time spent computing gains (all arms)
    gain_solves: int
    extra: dict = field(default_factory=dict)

    @property
    def min_margin(self):
        """(margin N m, t s, arm index, joint index) of the command nearest its bound."""
        best = None
        for i, a in enumerate(self.arms):
            m, t, j = a.min_margin
            if best is None or m < best[0]:
                best = (m, t, i, j)
        return best

    @property
    def within_bounds(self) -> bool:
        return self.min_margin[0] >= 0.0

    def energy(self, i: int) -> float:
        """Input energy of arm i, integral of u^T u dt (N^2 m^2 s)."""
        a = self.arms[i]
        return float(np.sum(np.sum(a.u ** 2, axis=1)[:-1]) * a.dt)

    def summary(self) -> dict:
        m, t, i, j = self.min_margin
        return {"structure": self.structure, "law": self.law, "object_mass": self.object_mass,
                "peak_error_mm": [a.peak_error * 1e3 for a in self.arms],
                "peak_input_norm": [a.peak_input_norm for a in self.arms],
                "energy": [self.energy(k) for k in range(len(self.arms))],
                "min_margin": m, "min_margin_t": t, "min_margin_arm": i, "min_margin_joint": j,
                "within_bounds": m >= 0.0,
                "peak_squeeze_N": None if self.loads is None or self.loads.u_ff is None
                else float(self.loads.squeeze.max()),
                "gain_ms_per_step": 1e3 * self.gain_seconds / max(1, self.extra.get("steps", 1))}


def simulate_arms(robots, traj, law="exact", structure: str = "independent", obj=None,
                  bases=None, q0s=None, angle_offsets=None, ik_task: str = "position",
                  load_task: str | None = None, Qbars=None, share: str = "old", dt: float = 1e-3,
                  gain_period: float | None = None, duration: float | None = None,
                  expansion: str = "middle", initial_errors=None,
                  flex_reference: str = "deflection", plants=None,
                  measurement_noise=None) -> MultiRun:
    """m arms on one object trajectory. robots: one Robot per arm (payload: what its own model
    carries; 0 when the object is `obj`); law: a name for every arm or a list of Law objects;
    obj: a RigidObject (None: no object); bases, q0s (IK seeds), angle_offsets: per arm;
    load_task: 'position' | 'planar' | 'full' (default: the IK task, 'full' for n >= 6).
    Model error and sensor noise (Monte-Carlo runs): plants, one Robot per arm (default: the
    robots), is what RK4 integrates and whose actuator line bounds the input, while the plan,
    the loads and the laws use `robots`; measurement_noise, per arm an array (steps + 1, nx) or
    None, is added to the state the law sees at each step (the recorded state is the true one)."""
    m = len(robots)
    plants = list(robots) if plants is None else list(plants)
    if len(plants) != m:
        raise ValueError(f"plants: {len(plants)} given for {m} arms")
    bases = [r.arms[i].base for i, r in enumerate(robots)] if bases is None else bases
    q0s = [None] * m if q0s is None else q0s
    angle_offsets = [0.0] * m if angle_offsets is None else angle_offsets
    T = traj.duration if duration is None else duration
    steps = int(round(T / dt))
    ts = np.arange(steps + 1) * dt
    ts_traj = np.minimum(ts, traj.duration)
    plans = [plan_arm(r, traj, ts_traj, b, q0, ik_task, off)
             for r, b, q0, off in zip(robots, bases, q0s, angle_offsets)]
    if load_task is None:
        load_task = "full" if robots[0].n >= 6 else ik_task
    loads = None
    if obj is not None:
        loads = compute_loads(plans, traj, ts_traj, obj, load_task, ik_task, Qbars, share)
    for i, p in enumerate(plans):
        p.x_des = desired_states(p, loads, i, dt, flex_reference)

    every = 1 if gain_period is None else max(1, int(round(gain_period / dt)))
    uniform = structure == "uniform"
    if structure not in ("independent", "uniform"):
        raise ValueError(f"unknown structure {structure!r} (independent | uniform)")
    if uniform:
        if law != "exact":
            raise ValueError("the uniform structure is the exact SDRE of the whole system (law 'exact')")
        U = UniformSDRE(robots)
        laws, law_name = None, U.name
    else:
        if isinstance(law, str):
            mid = len(ts) // 2 if expansion == "middle" else 0
            laws = [build_law(r, law, p.x_des[mid], p.q) for r, p in zip(robots, plans)]
        else:
            laws = list(law)
        if every > 1 and any(isinstance(L, OptimalSDCLaw) for L in laws):
            raise ValueError("gain_period: the optimal SDC law recomputes its gain every step")
        laws = [HeldGain(L, every) if every > 1 else L for L in laws]
        law_name = laws[0].name

    noise = [None] * m if measurement_noise is None else list(measurement_noise)
    for i, nz in enumerate(noise):
        if nz is not None and np.shape(nz) != (steps + 1, robots[i].nx):
            raise ValueError(f"measurement_noise[{i}]: shape {np.shape(nz)}, expected "
                             f"{(steps + 1, robots[i].nx)} (steps + 1, state size)")
    xs = [p.x_des[0].copy() for p in plans]
    if initial_errors is not None:
        xs = [x + np.asarray(e, float) for x, e in zip(xs, initial_errors)]
    nxs = [r.nx for r in robots]
    X = [np.zeros((steps + 1, nx)) for nx in nxs]
    Us, LO, HI = ([np.zeros((steps + 1, r.n)) for r in robots] for _ in range(3))
    gain_s, solves, G = 0.0, 0, None
    for k in range(steps + 1):
        xdes = [p.x_des[k] for p in plans]
        f6 = [None if loads is None else loads.wrench6(k, i) for i in range(m)]
        xm = [x if nz is None else x + nz[k] for x, nz in zip(xs, noise)]    # what the law measures
        t0 = time.perf_counter()
        if uniform:
            if k % every == 0:
                G = U.gain(xm)
                solves += 1
            us = U.control(G, xm, xdes, f6)
        else:
            us = [L.control(x, xd, fe) for L, x, xd, fe in zip(laws, xm, xdes, f6)]
            solves += m if k % every == 0 else 0
        gain_s += time.perf_counter() - t0
        for i, r in enumerate(plants):
            X[i][k] = xs[i]
            lo, hi = r.torque_bounds(r.actuator_velocity(xs[i]))
            Us[i][k], LO[i][k], HI[i][k] = us[i], lo, hi
        if k == steps:
            break
        for i, r in enumerate(plants):
            ua = np.clip(us[i], LO[i][k], HI[i][k])

            def f(t, s, r=r, ua=ua, fe=f6[i]):
                return r.dynamics(s, ua, fe)

            xs[i] = rk4_step(f, ts[k], xs[i], dt)
            if not np.all(np.isfinite(xs[i])):
                raise FloatingPointError(f"simulation diverged at t = {ts[k]:.3f} s (arm {i})")
    runs = []
    for i, (r, p) in enumerate(zip(robots, plans)):
        n = r.n
        q = X[i][:, :n]
        qd = X[i][:, n:2 * n] if r.flexible is None else X[i][:, 2 * n:3 * n]
        ee = np.array([r.ee_position(v) for v in q])          # arm base frame, as simulate.py
        ee_des = np.array([r.ee_position(v) for v in p.q])
        extra = {"base": np.asarray(p.base, float)}
        if r.flexible is not None:
            extra.update(theta=X[i][:, n:2 * n], thetad=X[i][:, 3 * n:])
        runs.append(ArmRun(robot=r.name, traj=traj.name, law=law_name if uniform else laws[i].name,
                           payload=r.payload, dt=dt,
                           t=ts, q=q, qd=qd, q_des=p.q, u=Us[i], u_lo=LO[i], u_hi=HI[i], ee=ee,
                           ee_des=ee_des, extra=extra))
    return MultiRun(arms=runs, loads=loads, structure=structure, law=law_name,
                    object_mass=0.0 if obj is None else obj.mass, gain_seconds=gain_s,
                    gain_solves=solves, extra={"steps": steps + 1, "dt": dt, "every": every})
