"""The thesis chapter's single-joint models and controllers (control.md section 5), with their
data in single_joint.toml: tendon force regulation, a flexible joint with a stiffening spring,
and backstepping position control of a flexible joint with a linear spring.

Everything integrates with the project's one integrator (integrate.rk4_step) and solves its
Riccati equations with the one exact solver (riccati.exact_sdre_gain). The backstepping law is
derived symbolically (sympy): the virtual inputs' derivatives are exact, never numerical.
"""
from __future__ import annotations

import tomllib
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from scout_model.integrate import rk4_step
from scout_model.riccati import exact_sdre_gain

DATA = Path(__file__).with_name("single_joint.toml")


@lru_cache(maxsize=1)
def data() -> dict:
    return tomllib.loads(DATA.read_text())


def step_metrics(t, y, y0: float, y1: float, t0: float = 0.0, band: float = 0.02) -> dict:
    """Rise time (10-90 %), overshoot (%), 2 % settling time and final error of a step y0 -> y1
    that starts at t0 (until the end of t)."""
    t, y = np.asarray(t), np.asarray(y)
    s = t >= t0
    t, y = t[s] - t0, y[s]
    span = y1 - y0
    f = (y - y0) / span
    i10 = np.argmax(f >= 0.1) if np.any(f >= 0.1) else None
    i90 = np.argmax(f >= 0.9) if np.any(f >= 0.9) else None
    rise = float(t[i90] - t[i10]) if i10 is not None and i90 is not None else float("nan")
    out = np.abs(f - 1) > band
    settle = float(t[np.nonzero(out)[0][-1] + 1]) if out[-1] == 0 and out.any() else (
        0.0 if not out.any() else float("nan"))
    return {"rise_s": rise, "overshoot_pct": float(max(0.0, (f.max() - 1) * 100)),
            "settling_s": settle, "final_error": float(y[-1] - y1)}


# --- tendon force regulation -------------------------------------------------------------------

@dataclass(frozen=True)
class Tendon:
    B: float
    k1: float
    k3: float
    c: float

    @staticmethod
    def load() -> "Tendon":
        d = data()["tendon"]
        return Tendon(d["inertia"], d["k1"], d["k3"], d["viscous"])

    def phi(self, th):
        return self.k1 * th + self.k3 * th ** 3

    def dphi(self, th):
        return self.k1 + 3 * self.k3 * th ** 2

    def angle_for(self, force: float) -> float:
        r = np.roots([self.k3, 0.0, self.k1, -force])
        return float(r[np.argmin(np.abs(r.imag))].real)

    def sdc(self, th):
        """A = [0, 1; -phi'(theta)/B, 0], B = [0; 1/B] (the chapter's form, restoring sign)."""
        return np.array([[0.0, 1.0], [-self.dphi(th) / self.B, -self.c / self.B]]), np.array([[0.0], [1.0 / self.B]])


def simulate_tendon(fixed: bool) -> dict:
    """Force steps with the SDRE (gain at the current motor angle) or fixed nominal gains (the
    SDRE gain at theta = 0, the slack tendon). u = phi(theta*) - G [theta - theta*, thetad]."""
    d = data()["tendon"]
    p = Tendon.load()
    Q, R = np.diag(d["Q"]), np.array([[d["R"]]])
    G0 = exact_sdre_gain(*p.sdc(0.0), Q, R)
    dt, T = d["dt"], d["duration"]
    steps = int(round(T / dt))
    t = np.arange(steps + 1) * dt
    ref = np.zeros_like(t)
    for t0, f in d["steps"]:
        ref[t >= t0 - 1e-12] = f
    x = np.zeros(2)
    F, U = np.zeros(steps + 1), np.zeros(steps + 1)
    for k in range(steps + 1):
        th_s = p.angle_for(ref[k])
        G = G0 if fixed else exact_sdre_gain(*p.sdc(x[0]), Q, R)
        u = p.phi(th_s) - float((G @ (x - np.array([th_s, 0.0])))[0])
        F[k], U[k] = p.phi(x[0]), u
        if k == steps:
            break
        x = rk4_step(lambda _t, s: np.array([s[1], (u - p.phi(s[0]) - p.c * s[1]) / p.B]), t[k], x, dt)
    (t0a, fa), (t0b, fb) = d["steps"]
    first = step_metrics(t[t < t0b], F[t < t0b], 0.0, fa, t0a)
    second = step_metrics(t, F, fa, fb, t0b)
    return {"t": t, "force": F, "u": U, "ref": ref, "first": first, "second": second,
            "stiffness_ratio": p.dphi(p.angle_for(fa)) / p.dphi(0.0)}


# --- flexible joint, stiffening spring ---------------------------------------------------------

@dataclass(frozen=True)
class FlexJoint:
    m: float
    b: float
    k0: float
    k2: float
    dq: float
    dth: float

    @staticmethod
    def load() -> "FlexJoint":
        d = data()["flexjoint"]
        return FlexJoint(d["link_inertia"], d["motor_inertia"], d["k0"], d["k2"], d["link_damping"],
                         d["motor_damping"])

    def k(self, delta):
        return self.k0 + self.k2 * delta ** 2

    def f(self, x, u, tau_ext):
        q, qd, th, thd = x
        ts = self.k(q - th) * (q - th)
        return np.array([qd, (-ts - self.dq * qd + tau_ext) / self.m, thd, (ts - self.dth * thd + u) / self.b])

    def sdc(self, x):
        kk = self.k(x[0] - x[2])
        m, b = self.m, self.b
        A = np.array([[0, 1, 0, 0], [-kk / m, -self.dq / m, kk / m, 0], [0, 0, 0, 1],
                      [kk / b, 0, -kk / b, -self.dth / b]], float)
        return A, np.array([[0.0], [0.0], [0.0], [1.0 / b]])


@dataclass(frozen=True)
class FlexRun:
    """A picklable flexible-joint run: 'sdre' every `every` steps, or 'fixed' gains."""
    law: str = "sdre"
    loaded: bool = False
    every: int = 1


def simulate_flexjoint(spec: FlexRun) -> dict:
    d = data()["flexjoint"]
    p = FlexJoint.load()
    Q, R = np.diag(d["Q"]), np.array([[d["R"]]])
    dt, T = d["dt"], d["duration"]
    steps = int(round(T / dt))
    t = np.arange(steps + 1) * dt
    tau = d["load"] if spec.loaded else 0.0
    r = np.roots([p.k2, 0.0, p.k0, -tau])           # static deflection: k(delta) delta = tau
    delta = float(r[np.argmin(np.abs(r.imag))].real)
    xd = np.array([d["target"], 0.0, d["target"] - delta, 0.0])
    u_ff = -tau                                     # the motor holds the spring's torque
    G0 = exact_sdre_gain(*p.sdc(np.zeros(4)), Q, R)   # nominal: the unloaded, undeflected spring
    x = np.array([0.0, 0.0, -delta, 0.0])             # at rest under the load
    Qs, Us = np.zeros(steps + 1), np.zeros(steps + 1)
    G = G0
    for k in range(steps + 1):
        if spec.law == "sdre" and k % spec.every == 0:
            G = exact_sdre_gain(*p.sdc(x), Q, R)
        u = u_ff - float((G @ (x - xd))[0])
        Qs[k], Us[k] = x[0], u
        if k == steps:
            break
        x = rk4_step(lambda _t, s: p.f(s, u, tau), t[k], x, dt)
        if not np.all(np.isfinite(x)):
            return {"t": t, "q": Qs, "u": Us, "diverged": True, "ise": float("inf"),
                    "metrics": step_metrics(t[:k + 1], Qs[:k + 1], 0.0, d["target"])}
    e = Qs - d["target"]
    return {"t": t, "q": Qs, "u": Us, "diverged": False, "ise": float(np.sum(e[:-1] ** 2) * dt),
            "metrics": step_metrics(t, Qs, 0.0, d["target"]), "peak_u": float(np.abs(Us).max()),
            "stiffness_ratio": p.k(delta) / p.k0}


# --- backstepping, linear spring ---------------------------------------------------------------

@lru_cache(maxsize=1)
def backstepping_law():
    """u_joint(x1..x4; r, K1..K4, a1, a2, a3, c) for the strict-feedback chain x1' = x2,
    x2' = x3, x3' = x4, x4' = -a1 x2 - a2 x3 - a3 x4 + c u (x = q and its derivatives):
    z1 = x1 - r, alpha_i chosen so V = sum z_i^2 / 2 has V' = -sum K_i z_i^2; the alpha_i'
    are exact derivatives along the chain (sympy), as the thesis advises."""
    import sympy as sp
    x = sp.symbols("x1:5", real=True)
    r, a1, a2, a3, c = sp.symbols("r a1 a2 a3 c", real=True)
    K = sp.symbols("K1:5", positive=True)
    f = [x[1], x[2], x[3]]                      # x1'..x3'; x4' holds the input

    def ddt(expr):                              # along x' = f (expr depends on x1..x3 only)
        return sum(sp.diff(expr, x[i]) * f[i] for i in range(3))

    z1 = x[0] - r
    al1 = -K[0] * z1
    z2 = x[1] - al1
    al2 = -z1 - K[1] * z2 + ddt(al1)
    z3 = x[2] - al2
    al3 = -z2 - K[2] * z3 + ddt(al2)
    z4 = x[3] - al3
    u = (a1 * x[1] + a2 * x[2] + a3 * x[3] - z3 - K[3] * z4 + ddt(al3)) / c
    return sp.lambdify((x, r, K, (a1, a2, a3), c), sp.expand(u), "math")


def design_model(damped: bool = True):
    """(a1, a2, a3, c) of q'''' = -a1 q' - a2 q'' - a3 q''' + c (N u), from the link m qdd +
    b_q qd = K (theta - q) and the motor b thetadd + b_theta thetad = N u - K (theta - q).
    damped=False gives the chapter's form, its zero-damping limit:
    q'''' = -(b + m) K / (b m) qdd + K / (b m) (N u)."""
    d = data()["backstepping"]
    m, b, K = d["link_inertia"], d["motor_inertia"], d["stiffness"]
    bq, bth = (d["link_damping"], d["motor_damping"]) if damped else (0.0, 0.0)
    c = K / (b * m)
    return ((bth + bq) * c, (b + m + bth * bq / K) * c, (b * bq + bth * m) / K * c), c


@dataclass(frozen=True)
class BackRun:
    K1: float
    K2: float
    saturate: bool = False
    delay_ms: float = 0.0
    damped_design: bool = True


def simulate_backstepping(spec: BackRun) -> dict:
    d = data()["backstepping"]
    m, b, K = d["link_inertia"], d["motor_inertia"], d["stiffness"]
    bq, bth, N = d["link_damping"], d["motor_damping"], d["gear_ratio"]
    coeffs, c = design_model(spec.damped_design)
    law = backstepping_law()
    gains = (spec.K1, spec.K2, d["K3"], d["K4"])
    Tc, sub = d["control_dt"], d["substeps"]
    steps = int(round(d["duration"] / Tc))
    delay = int(round(spec.delay_ms * 1e-3 / Tc))
    buf = [0.0] * delay
    s = np.zeros(4)                              # plant: q, qd, theta, thetad

    def plant(_t, y, uj):
        q, qd, th, thd = y
        ts = K * (th - q)
        return np.array([qd, (ts - bq * qd) / m, thd, (uj - ts - bth * thd) / b])

    t = np.arange(steps + 1) * Tc
    Q, U = np.zeros(steps + 1), np.zeros(steps + 1)
    sat = 0
    for k in range(steps + 1):
        q, qd, th, thd = s
        qdd = (K * (th - q) - bq * qd) / m       # the measured chain x = (q, qd, qdd, qddd)
        qddd = (K * (thd - qd) - bq * qdd) / m
        u = law((q, qd, qdd, qddd), d["step"], gains, coeffs, c) / N     # motor torque
        if spec.saturate and abs(u) > d["saturation"]:
            u = float(np.sign(u)) * d["saturation"]
            sat += 1
        buf.append(u)
        ua = buf.pop(0)
        Q[k], U[k] = q, u
        if k == steps:
            break
        for j in range(sub):
            s = rk4_step(lambda tt, y: plant(tt, y, N * ua), t[k] + j * Tc / sub, s, Tc / sub)
        if not np.all(np.isfinite(s)) or abs(s[0]) > 1e3:
            return {"t": t[:k + 1], "q": Q[:k + 1], "u": U[:k + 1], "diverged": True,
                    "diverged_at_s": float(t[k]),
                    "metrics": {"rise_s": float("nan"), "overshoot_pct": float("nan"),
                                "settling_s": float("nan"), "final_error": float("nan")},
                    "peak_u": float(np.abs(U[:k + 1]).max()), "saturated_fraction": sat / (k + 1)}
    return {"t": t, "q": Q, "u": U, "diverged": False, "metrics": step_metrics(t, Q, 0.0, d["step"]),
            "peak_u": float(np.abs(U).max()), "saturated_fraction": sat / (steps + 1)}


def summary(res: dict) -> dict:
    """A run without its arrays (for sweeps over the runner)."""
    return {k: v for k, v in res.items() if not isinstance(v, np.ndarray)}


def flexjoint_task(spec: FlexRun) -> dict:
    out = simulate_flexjoint(spec)
    return summary(out) | {"q_coarse": out["q"][::10].tolist()}


def backstepping_task(spec: BackRun) -> dict:
    out = simulate_backstepping(spec)
    return summary(out) | {"q_coarse": out["q"][::10].tolist()}
