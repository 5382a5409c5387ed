"""Figures of a run folder (PNG, matplotlib), as in the study, and of a plan (`traj show`).

From telemetry.csv and plan.json: joint angles desired vs measured per arm (with the planned
waypoints), end-effector error vs time, end-effector paths in 3D, torque and speed commands,
and for cooperative runs each arm's share of the load and the internal force.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .record import CHANNELS, load_csv


def _plt():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _save(fig, path: Path) -> Path:
    tmp = path.with_name(path.stem + ".tmp.png")
    fig.savefig(tmp, dpi=110, bbox_inches="tight")
    tmp.replace(path)
    return path


class RunData:
    def __init__(self, run_dir):
        self.dir = Path(run_dir)
        if not (self.dir / "telemetry.csv").exists():
            raise FileNotFoundError(f"{self.dir}: no telemetry.csv (not a run folder?)")
        self.d = load_csv(self.dir / "telemetry.csv")
        p = self.dir / "plan.json"
        self.plans = json.loads(p.read_text()) if p.exists() else {}
        self.plan = self.plans.get("main", {})
        self.arms = self.plan.get("arms") or sorted({c.split("_")[1] for c in self.d
                                                      if c.startswith("err_")})
        self.active = self.plan.get("active") or [True] * len(self.arms)
        self.n = 3
        self.phase = self.d.get("phase", np.array([]))
        self.main = self.phase == "main"

    def t(self, which="main") -> np.ndarray:
        if which == "main":
            return self.d["traj_time_ms"][self.main] * 1e-3
        return self.d["host_time_s"] - self.d["host_time_s"][0]

    def col(self, name, which="main") -> np.ndarray:
        v = self.d[name]
        return v[self.main] if which == "main" else v


# The panels, drawn into axes the caller made: the run folder's figures and the live view
# (live_view.py) lay out the same panels, so both show the same lines. Each returns its data
# lines by telemetry column, so that a caller can move them to new data.
def draw_joints(axs, a: int, name: str, n: int, t, col, waypoints=None) -> dict:
    """Arm a's joint angles, measured and desired, one axis per joint; waypoints: (times, q)."""
    lines = {}
    for j in range(n):
        c = CHANNELS[a * n + j]
        ax = axs[j]
        lines[f"q_{c}"], = ax.plot(t, col(f"q_{c}"), label="measured (pot)")
        lines[f"q_des_{c}"], = ax.plot(t, col(f"q_des_{c}"), "--", label="desired (interpolated)")
        if waypoints is not None:
            ax.plot(waypoints[0], waypoints[1][:, a, j], "k.", ms=4, label="waypoints")
        ax.set_ylabel(f"q{j + 1} (rad)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=7, loc="best")
    axs[0].set_title(f"{name} arm: joint angles")
    return lines


def draw_error(ax, shown, t, col, xlabel: str) -> dict:
    """End-effector error per arm; shown: (arm name, legend label) of the arms to draw."""
    lines = {}
    for name, label in shown:
        lines[f"err_{name}_mm"], = ax.plot(t, col(f"err_{name}_mm"), label=label)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("end-effector error (mm)")
    ax.set_title("end-effector position error (measured vs desired)")
    ax.grid(alpha=0.3)
    if shown:
        ax.legend(fontsize=8)
    return lines


def draw_torques_speeds(axs, chans, t, col, xlabel: str) -> dict:
    """Torque commands (axs[0]) and the servos' speed commands (axs[1]) of the channels."""
    lines = {}
    for c in chans:
        lines[f"u_{c}"], = axs[0].plot(t, col(f"u_{c}"), label=c)
        lines[f"speed_{c}"], = axs[1].plot(t, col(f"speed_{c}"), label=c)
    axs[0].set_ylabel("torque command u (N m)")
    axs[1].set_ylabel("servo speed command")
    axs[1].set_ylim(0, 265)
    axs[1].set_xlabel(xlabel)
    axs[0].set_title("law + feed-forward torque, and the speed map's output")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
    return lines


def active_channels(active, n: int) -> list[str]:
    """The channels of the arms that follow the trajectory, in CHANNELS order."""
    return [c for i, c in enumerate(CHANNELS) if active[i // n]]


def plot_run(run_dir) -> list[Path]:
    """Every figure of a run folder into RUN_DIR/plots/; returns the paths."""
    plt = _plt()
    r = RunData(run_dir)
    out = r.dir / "plots"
    out.mkdir(exist_ok=True)
    paths = []
    which = "main" if r.main.any() else "all"
    t = r.t(which)
    xlabel = "trajectory time (s)" if which == "main" else "host time (s)"
    plan_t = np.asarray(r.plan.get("times", []), dtype=float)
    plan_q = np.asarray(r.plan.get("q", []), dtype=float)

    col = lambda name: r.col(name, which)
    waypoints = (plan_t, plan_q) if plan_q.size and which == "main" else None

    # joints: desired vs measured, per arm
    for a, name in enumerate(r.arms):
        fig, axs = plt.subplots(r.n, 1, figsize=(7, 2.2 * r.n), sharex=True)
        draw_joints(axs, a, name, r.n, t, col, waypoints if r.active[a] else None)
        axs[-1].set_xlabel(xlabel)
        paths.append(_save(fig, out / f"joints_{name}.png"))
        plt.close(fig)

    # end-effector error
    fig, ax = plt.subplots(figsize=(7, 3))
    shown = [(name, f"{name} (peak {np.nanmax(e):.1f} mm)") for name in r.arms
             if np.isfinite(e := col(f"err_{name}_mm")).any()]
    draw_error(ax, shown, t, col, xlabel)
    paths.append(_save(fig, out / "ee_error.png"))
    plt.close(fig)

    # 3D paths
    fig = plt.figure(figsize=(6, 5))
    ax = fig.add_subplot(projection="3d")
    for a, name in enumerate(r.arms):
        m = [r.col(f"ee_{name}_{x}", which) for x in "xyz"]
        ax.plot(*m, label=f"{name} measured")
        dsr = [r.col(f"ee_des_{name}_{x}", which) for x in "xyz"]
        if np.isfinite(dsr[0]).any():
            ax.plot(*dsr, "--", label=f"{name} desired")
    ee = np.asarray(r.plan.get("ee_des", []), dtype=float)
    if ee.size:
        ax.plot(ee[:, 0], ee[:, 1], ee[:, 2], "k.", ms=4, label="waypoints")
    ax.set_xlabel("X (m)")
    ax.set_ylabel("Y (m)")
    ax.set_zlabel("Z (m)")
    ax.set_title("end-effector paths")
    ax.legend(fontsize=7)
    paths.append(_save(fig, out / "ee_paths_3d.png"))
    plt.close(fig)

    # torques and speed commands
    fig, axs = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    draw_torques_speeds(axs, active_channels(r.active, r.n), t, col, xlabel)
    paths.append(_save(fig, out / "torques_speeds.png"))
    plt.close(fig)

    # load share (cooperative)
    fe_arm = r.plan.get("f_e_arm")
    if fe_arm is not None and sum(r.active) > 1:
        paths.append(plot_load_share(r.plan, out / "load_share.png"))
    return paths


def plot_load_share(plan: dict, path: Path) -> Path:
    plt = _plt()
    t = np.asarray(plan["times"], dtype=float)
    fe = np.asarray(plan["f_e"], dtype=float)
    fa = np.asarray(plan["f_e_arm"], dtype=float)
    ff = np.asarray(plan["ff"], dtype=float)
    fig, axs = plt.subplots(3, 1, figsize=(7, 7), sharex=True)
    for k, x in enumerate("xyz"):
        axs[0].plot(t, fe[:, k], "k--", lw=1, label=f"object f_e,{x}" if k == 2 else None)
    for a, name in enumerate(plan["arms"]):
        if not plan["active"][a]:
            continue
        for k, x in enumerate("xyz"):
            axs[0].plot(t, fa[:, a, k], label=f"{name} f_{x}")
        for j in range(ff.shape[2]):
            axs[2].plot(t, ff[:, a, j], label=f"{name} joint {j + 1}")
    if plan.get("internal") is not None:
        internal = np.asarray(plan["internal"], dtype=float)
        for k, x in enumerate("xyz"):
            axs[1].plot(t, internal[:, k], label=f"internal {x}")
    axs[0].set_ylabel("force on EE (N)")
    axs[1].set_ylabel("internal force (N)")
    axs[2].set_ylabel("feed-forward (N m)")
    axs[2].set_xlabel("time (s)")
    axs[0].set_title(f"load sharing ({plan.get('share')}), {plan.get('load_kg')} kg")
    for ax in axs:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=3)
    _save(fig, path)
    plt.close(fig)
    return path


def plot_plan(plan, path) -> Path:
    """A plan's joint paths per arm and its Cartesian path (`scout-host traj show --plot`)."""
    plt = _plt()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tr = plan.traj
    tt = np.linspace(0.0, plan.duration, 300)
    P = tr.position(tt)
    fig = plt.figure(figsize=(11, 6))
    arms = [a for a, on in enumerate(plan.active) if on]
    for i, a in enumerate(arms):
        ax = fig.add_subplot(2, 2, 1 + i)
        for j in range(plan.q.shape[2]):
            ax.plot(plan.times, plan.q[:, a, j], ".-", label=f"q{j + 1}")
        ax.set_title(f"{plan.arm_names[a]} arm: waypoint joints (rad)")
        ax.set_xlabel("time (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    ax = fig.add_subplot(2, 2, 3)
    for k, x in enumerate("XYZ"):
        ax.plot(tt, P[:, k], label=x)
        ax.plot(plan.times, plan.ee_des[:, k], "k.", ms=3)
    ax.set_title(f"{plan.name}: Cartesian path (m)")
    ax.set_xlabel("time (s)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    ax = fig.add_subplot(2, 2, 4, projection="3d")
    ax.plot(P[:, 0], P[:, 1], P[:, 2])
    ax.plot(plan.ee_des[:, 0], plan.ee_des[:, 1], plan.ee_des[:, 2], "k.", ms=4)
    for a in arms:
        base = np.asarray(plan.robot.arms[a].base)
        ax.plot([base[0]], [base[1]], [base[2]], "s", label=f"{plan.arm_names[a]} base")
    ax.set_xlabel("X")
    ax.set_ylabel("Y")
    ax.set_zlabel("Z")
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)
    plt.close(fig)
    return path
