"""Ideal-torque closed loop of one arm: the law at a fixed period, the plant by RK4 (integrate.py).
The loop itself is multiarm.simulate_arms (m arms, with or without a carried object); this module
keeps the single-arm entry point, its result type and its summary and plot.

Actuators are ideal torque sources limited by the DC-motor line of scout.md; a commanded torque
outside [u_min(qd), u_max(qd)] is clipped by the plant and the run is flagged (the DLCC
criterion: no input touches its bound). The payload is a point mass at the end effector, known
to the law (it is part of the model the law is built on, as in the study's u_add).
"""
from __future__ import annotations

from pathlib import Path

from .arm_run import ArmRun
from .laws import make_law
from .model import load_robot
from .multiarm import simulate_arms
from .trajectory import load_trajectory

__all__ = ["ArmRun", "simulate_arm", "summary_lines", "print_summary", "plot_run"]


def simulate_arm(robot, traj="line_traj", law="psa1", payload: float = 0.0, dt: float = 1e-3,
                 arm: int = 0, expansion="middle", duration: float | None = None,
                 initial_error=None) -> ArmRun:
    """One arm alone: the m = 1 case of multiarm.simulate_arms (the one closed loop)."""
    r = load_robot(robot, payload) if isinstance(robot, str) else robot.with_payload(payload)
    tr = load_trajectory(traj) if isinstance(traj, str) else traj
    L = make_law(r, law, expansion=expansion, traj=tr.path) if isinstance(law, str) else law
    run = simulate_arms([r], tr, law=[L], bases=[r.arms[arm].base], dt=dt, duration=duration,
                        initial_errors=None if initial_error is None else [initial_error])
    return run.arms[0]


def summary_lines(res: ArmRun) -> list[str]:
    m, tm, jm = res.min_margin
    return [f"{res.robot} on {res.traj}, law {res.law}, payload {res.payload:.4g} kg, "
            f"step {res.dt * 1e3:.3g} ms (ideal torque actuators)",
            f"  peak end-effector error: {res.peak_error * 1e3:.3f} mm "
            f"(final {res.ee_error[-1] * 1e3:.3f} mm)",
            f"  peak input norm:         {res.peak_input_norm:.4f} N m",
            f"  smallest bound margin:   {m:.4f} N m at t = {tm:.3f} s, joint {jm + 1}"
            + ("" if m >= 0 else "  (OUTSIDE the actuator bound: command clipped)")]


def print_summary(res: ArmRun) -> None:
    print("\n".join(summary_lines(res)))


def plot_run(res: ArmRun, path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 2, figsize=(11, 7))
    for j in range(res.q.shape[1]):
        ax[0, 0].plot(res.t, res.q_des[:, j], "--", color=f"C{j}", label=f"q{j + 1} desired")
        ax[0, 0].plot(res.t, res.q[:, j], color=f"C{j}", label=f"q{j + 1}")
        ax[1, 0].plot(res.t, res.u[:, j], color=f"C{j}", label=f"u{j + 1}")
        ax[1, 0].plot(res.t, res.u_hi[:, j], ":", color=f"C{j}")
        ax[1, 0].plot(res.t, res.u_lo[:, j], ":", color=f"C{j}")
    ax[0, 0].set(xlabel="t (s)", ylabel="joint angle (rad)", title="joints")
    ax[0, 0].legend(fontsize=7, ncol=2)
    ax[0, 1].plot(res.t, res.ee_error * 1e3)
    ax[0, 1].set(xlabel="t (s)", ylabel="mm", title="end-effector error")
    ax[1, 0].set(xlabel="t (s)", ylabel="N m", title="torques (dotted: actuator bounds)")
    ax[1, 0].legend(fontsize=7)
    ax[1, 1].plot(res.ee_des[:, 0], res.ee_des[:, 2], "--", label="desired")
    ax[1, 1].plot(res.ee[:, 0], res.ee[:, 2], label="actual")
    ax[1, 1].set(xlabel="X (m)", ylabel="Z (m)", title="end-effector path (arm base frame)")
    ax[1, 1].legend()
    fig.suptitle(f"{res.robot} {res.traj}: law {res.law}, payload {res.payload} kg")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
