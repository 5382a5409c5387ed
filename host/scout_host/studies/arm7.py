"""Study case B (studies.md): four 7-DoF arms (prismatic joint 3) carrying 5 kg on the helix,
and the solve time of the independent against the uniform structure as arms are added."""
from __future__ import annotations

import numpy as np

from scout_model.ik import joint_samples
from scout_model.model import load_robot
from scout_model.trajectory import load_trajectory

from .registry import case
from .report import CaseResult, Row, plot_runs
from .tasks import RunSpec, evaluate_full
from .timing import solve_times

DT = 5e-4           # s: the fastest closed-loop poles are ~1.4..1.8e3 rad/s (Q = 1e4, R = 1e-3)
PAYLOAD = 5.0


def helix(arms=(0, 1, 2, 3), **kw) -> RunSpec:
    return RunSpec(robot="arm7", traj="helix7", arms=tuple(arms), mode="coop", payload=PAYLOAD,
                   ik_task="position", seed_from_initial_q=True, dt=DT, **kw)


def geometry_check(robot) -> float:
    """Spread (m) of the four end effectors at the stated initial joints (arm7.toml's d2 note)."""
    P = np.array([robot.fk(a.initial_q)[:3, 3] + np.asarray(a.base) for a in robot.arms])
    return float(np.ptp(P, axis=0).max()), P.mean(axis=0)


def scaling(robot, samples: int = 12) -> list[dict]:
    """Gain computation per update, independent vs uniform, for 1..4 arms at helix states."""
    tr = load_trajectory("helix7")
    ts = np.linspace(0, tr.duration, samples)
    per_arm = []
    for a in robot.arms:
        q, qd, _ = joint_samples(robot, tr, ts, base=a.base, q0=a.initial_q)
        per_arm.append(np.hstack([q, qd]))
    out = []
    for m in range(1, len(robot.arms) + 1):
        states = [[per_arm[i][k] for i in range(m)] for k in range(samples)]
        out.append(solve_times([robot] * m, states))
    return out


@case("arm7-helix", "Four 7-DoF arms on the helix with 5 kg; independent vs uniform solve time",
      minutes=9, robots=("arm7",))
def arm7_helix(ctx) -> CaseResult:
    robot = load_robot("arm7")
    spread, centre = geometry_check(robot)
    specs = {"independent": helix(), "uniform (first 0.25 s)": helix(structure="uniform", duration=0.25)}
    ctx.say(f"  full runs: {', '.join(specs)} (dt = {DT * 1e3:g} ms; the helix takes ~10 min)")
    full = dict(zip(specs, ctx.runner.map(evaluate_full, list(specs.values()))))
    ind, uni = full["independent"], full["uniform (first 0.25 s)"]
    K = len(uni.arms[0].t)
    dq = max(float(np.abs(a.q[:K] - b.q).max()) for a, b in zip(ind.arms, uni.arms))
    ctx.say("  timing the gain computation for 1..4 arms (serial)")
    sc = scaling(robot)
    rows = [Row("ee_spread_at_q0_mm", "spread of the 4 end effectors at the stated q(0)", spread * 1e3,
                "mm", 0.0, "one point",
                note=f"at ({centre[0]:.3f}, {centre[1]:.3f}, {centre[2]:.3f}) m with d2 = 0.1 "
                     "(arm7.toml: the printed d2 = 0.5 leaves them 0.70 m apart)")]
    for i, a in enumerate(ind.arms):
        rows.append(Row(f"peak_error_arm{i + 1}_mm", f"peak end-effector error, arm {i + 1}",
                        a.peak_error * 1e3, "mm", None, note=f"final {a.ee_error[-1] * 1e3:.3g} mm"))
    rows += [
        Row("peak_input_norm", "peak input norm (largest arm)", max(a.peak_input_norm for a in ind.arms),
            "N m", None),
        Row("min_margin", "smallest bound margin", ind.min_margin[0], "N m", None,
            note="the actuator lines are ASSUMED (200 N m, 10 rad/s): the study gives none"),
        Row("squeeze_peak_N", "internal force, peak (OLD, Qbar = I7)", float(ind.loads.squeeze.max()),
            "N", None, note=f"object weight {PAYLOAD * 9.81:.1f} N"),
        Row("uniform_vs_independent_dq", "uniform vs independent, first 0.25 s: max joint difference",
            dq, "rad", 0.0, "same"),
    ]
    for s in sc:
        rows.append(Row(f"solve_ms_{s['arms']}arms", f"gain update, {s['arms']} arm(s): independent / "
                        f"uniform ({s['states']} states)", f"{s['independent_ms']:.2f} / "
                        f"{s['uniform_ms']:.2f} ms", "", None,
                        note=f"uniform costs {s['ratio']:.1f}x; gains agree to {s['max_rel_gain_difference']:.0e}"))
    fig = "arm7_helix.png"
    plot_runs({"independent": ind}, ctx.out / fig, f"four 7-DoF arms, helix, {PAYLOAD} kg, exact SDRE")
    _plot_scaling(sc, ctx.out / "arm7_solve_time.png")
    return CaseResult("arm7-helix", "Four 7-DoF arms on the helix (5 kg)", rows, notes=[
        f"Law: the exact SDRE per step (Q = 10000 diag(1_7, 0_7), R = 0.001 I7), control period and "
        f"RK4 step {DT * 1e3:g} ms: the fastest closed-loop poles are ~1.4..1.8e3 rad/s, and the "
        "sampled loop at 1 ms is unstable (the Riccati solve fails within the first steps).",
        "Tasks: each gripper's position follows the helix (inverse kinematics by the one Newton "
        "solver, minimum-norm redundancy resolution, seeded by the stated q(0)); OLD uses the full "
        "6 x 7 Jacobian with a 6-D wrench (lumped mass: zero moment). For n > 6 the study's "
        "pseudo-inverse form of eqs 7-9 breaks the arm equation by the null-space part of h; "
        "cooperative.distribute solves the same minimisation exactly (equal to eqs 7-9 for square J).",
        "The study says the uniform form gets hard beyond four arms; the table gives the cost per gain "
        "update for 1..4 arms (median of 12 helix states, one core, single-threaded BLAS).",
    ], details={"runs": {k: v.summary() for k, v in full.items()}, "scaling": sc},
        figures=[fig, "arm7_solve_time.png"])


def _plot_scaling(sc, path):
    from .report import _plt
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    x = [s["states"] for s in sc]
    ax.plot(x, [s["independent_ms"] for s in sc], "o-", label="independent (m Riccati of 14)")
    ax.plot(x, [s["uniform_ms"] for s in sc], "s-", label="uniform (1 Riccati of 14 m)")
    ax.set(xlabel="states", ylabel="ms per gain update", title="7-DoF arms: solve time by state size")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
