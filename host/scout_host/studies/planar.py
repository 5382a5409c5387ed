"""Study case A (studies.md): two planar 3-DoF arms carrying an object with orientation, on the
circle and the line; and the optimal-SDC variant against the general one on the circle."""
from __future__ import annotations

import math

import numpy as np

from .registry import case
from .report import CaseResult, Row, plot_dlcc, plot_runs
from .sweep import where
from .tasks import RunSpec, evaluate_full

TOL = 5e-3          # kg (5 g on loads of kilograms)
BOX = (0.5, 0.1)    # m: the object's b, l (not given): I_zz,p = m (b^2 + l^2) / 12
STUDY = {
    "planar_circle": {"left": 1.09, "right": 2.29, "sum": 3.38, "red": (24.0, 29.0), "qbl": 0.49,
                      "dlcc": 10.2},
    "planar_line": {"left": 3.515, "right": 3.21, "sum": 6.725, "red": (40.0, 19.0), "qbl": 0.69,
                    "dlcc": 10.67},
}


def alone(arm: int, traj: str, law: str = "exact") -> RunSpec:
    return RunSpec(robot="planar3", traj=traj, arms=(arm,), mode="alone", law=law, ik_task="planar",
                   angle_offsets=((0.0, math.pi)[arm],), seed_from_initial_q=True)


def coop(traj: str, qbl: float = 1.0, **kw) -> RunSpec:
    return RunSpec(robot="planar3", traj=traj, arms=(0, 1), mode="coop", ik_task="planar",
                   angle_offsets=(0.0, math.pi), object_dims=BOX, qbar_scale=(qbl, 1.0),
                   seed_from_initial_q=True, **kw)


NOTES = [
    "Law: the exact SDRE per step (Q = 10000 diag(1,1,1,0,0,0), R = 0.001 I3, independent), 1 ms "
    "control period and RK4 step, ideal torque actuators clipped to the DC-motor line.",
    "Alone: the object as a point mass in the arm's model (the single-arm setup of the study; its "
    f"small I_zz,p is left out). Cooperative: the object as a box b x l = {BOX[0]} x {BOX[1]} m "
    "(not given by the study; I_zz,p wd is < 0.1 % of the torques) whose wrench of the desired "
    "motion OLD shares at the desired states; both grippers hold its centre, the right one "
    "from the other side (psi_r = psi_l + pi).",
    "Error reductions compare each arm alone at the study's single-arm load with the cooperation "
    "at the study's total, all loads within bounds here. Alone, the payload's inertia goes through "
    "the feedback (the law has no qdd_des feed-forward); in the cooperation the object's wrench "
    "of the desired motion is compensated in u_add, so the error no longer grows with the load.",
]


def _planar(ctx, traj: str) -> CaseResult:
    S = STUDY[traj]
    named = {"left alone": alone(0, traj), "right alone": alone(1, traj),
             f"coop Qbar_l = {S['qbl']}": coop(traj, S["qbl"]), "coop Qbar = I": coop(traj)}
    res = ctx.dlcc(named, hi={n: 4.0 if 'alone' in n else 12.0 for n in named}, tol=TOL)
    dl, dr = res["left alone"]["dlcc_kg"], res["right alone"]["dlcc_kg"]
    dq = res[f"coop Qbar_l = {S['qbl']}"]["dlcc_kg"]
    di = res["coop Qbar = I"]["dlcc_kg"]
    runs = {"left alone": alone(0, traj).with_payload(S["left"]),
            "right alone": alone(1, traj).with_payload(S["right"]),
            "coop": coop(traj, payload=S["sum"]),
            "coop at DLCC": coop(traj, S["qbl"], payload=dq)}
    ctx.say(f"  full runs: {', '.join(runs)}")
    full = dict(zip(runs, ctx.runner.map(evaluate_full, list(runs.values()))))
    la, ra, co = full["left alone"], full["right alone"], full["coop"]
    el, er = la.arms[0].peak_error, ra.arms[0].peak_error
    cl, cr = co.arms[0].peak_error, co.arms[1].peak_error
    El, Er = la.energy(0), ra.energy(0)
    Cl, Cr = co.energy(0), co.energy(1)
    rows = [
        Row("dlcc_left", "DLCC, left arm alone", dl, "kg", S["left"], digits=4,
            note=f"binds: {where(res['left alone']['first_fail'])}"),
        Row("dlcc_right", "DLCC, right arm alone", dr, "kg", S["right"], digits=4,
            note=f"binds: {where(res['right alone']['first_fail'])}"),
        Row("dlcc_sum", "sum of the arms alone", dl + dr, "kg", S["sum"], digits=4),
        Row("error_left_alone_mm", f"peak error, left alone at {S['left']} kg", el * 1e3, "mm", None),
        Row("error_right_alone_mm", f"peak error, right alone at {S['right']} kg", er * 1e3, "mm", None),
        Row("error_reduction_left_pct", f"error reduction, left, cooperating at {S['sum']} kg (Qbar = I)",
            100 * (1 - cl / el), "%", S["red"][0], note=f"{el * 1e3:.3g} -> {cl * 1e3:.3g} mm"),
        Row("error_reduction_right_pct", "error reduction, right", 100 * (1 - cr / er), "%", S["red"][1],
            note=f"{er * 1e3:.3g} -> {cr * 1e3:.3g} mm"),
        Row("energy_left_ratio", "input energy, left: cooperating / alone", Cl / El, "", None,
            note="the study: less input energy (< 1)"),
        Row("energy_right_ratio", "input energy, right: cooperating / alone", Cr / Er, "", None),
        Row("dlcc_coop_qbar", f"cooperative DLCC, Qbar_l = {S['qbl']} I, Qbar_r = I", dq, "kg", S["dlcc"],
            digits=4, note=f"binds: {where(res[f'coop Qbar_l = ' + str(S['qbl'])]['first_fail'])}"),
        Row("dlcc_coop_identity", "cooperative DLCC, Qbar = I", di, "kg", None, digits=4,
            note=f"binds: {where(res['coop Qbar = I']['first_fail'])}"),
        Row("capacity_ratio", "cooperative DLCC (Qbar_l) / sum alone", dq / (dl + dr), "",
            S["dlcc"] / S["sum"]),
        Row("squeeze_at_dlcc_N", "internal force at the cooperative DLCC, peak",
            float(full["coop at DLCC"].loads.squeeze.max()), "N", None),
    ]
    name = traj.replace("_", "-")
    figs = [f"{traj}.png", f"{traj}_dlcc.png"]
    plot_runs({"alone": _pair(la, ra), "coop": co}, ctx.out / figs[0],
              f"{traj}: each arm alone ({S['left']}, {S['right']} kg) and cooperating ({S['sum']} kg)")
    plot_dlcc(list(res.values()), ctx.out / figs[1], f"{traj}: DLCC searches")
    return CaseResult(name, f"Planar 2 x 3-DoF, {traj.split('_')[1]}: DLCCs alone and cooperating",
                      rows, notes=NOTES + _diff_note(traj, dl, dr, S),
                      details={"searches": res, "runs": {k: v.summary() for k, v in full.items()}},
                      figures=figs)


def _pair(a, b):
    """Two single-arm runs shown as one two-arm run (same figure layout)."""
    from scout_model.multiarm import MultiRun
    return MultiRun(arms=[a.arms[0], b.arms[0]], loads=None, structure=a.structure, law=a.law,
                    object_mass=0.0, gain_seconds=0.0, gain_solves=0)


def _diff_note(traj, dl, dr, S) -> list[str]:
    el, er = 100 * (dl / S["left"] - 1), 100 * (dr / S["right"] - 1)
    if max(abs(el), abs(er)) < 2:
        return [f"The arms alone agree with the study's {S['left']} / {S['right']} kg within "
                f"{el:+.1f} / {er:+.1f} %."]
    return [f"The arms alone differ from the study's {S['left']} / {S['right']} kg by "
            f"{el:+.0f} / {er:+.0f} %. On the line the same model agrees within 0.5 %, so the model "
            "and the criterion are not the cause in general; on the circle the left arm binds at "
            "t = 0 (joint 1 holding the outstretched arm while the path already moves at 0.5 m/s), "
            "where the study's own data fix the torque: by hand 52 N m of the 94 N m available plus "
            "19.6 N m per kg, i.e. 2.16 kg. `scout-host study planar-circle-alone` tests the other "
            "readings (bound models, gravity sign, the object's and the circle's direction, the "
            "gripper's orientation, the elbow branch, a start at rest, 'alone' as an extreme Qbar, "
            "the payload counted twice): none gives 1.09 kg for the left arm together with the "
            "right arm's 2.29 kg. We tuned nothing to it."]


@case("planar-circle", "Planar 2 x 3-DoF, circle: DLCCs alone (1.09, 2.29 kg) and cooperating (10.2 kg)",
      minutes=20, robots=("planar3",))
def planar_circle(ctx) -> CaseResult:
    return _planar(ctx, "planar_circle")


@case("planar-line", "Planar 2 x 3-DoF, line: DLCCs alone (3.515, 3.21 kg) and cooperating (10.67 kg)",
      minutes=18, robots=("planar3",))
def planar_line(ctx) -> CaseResult:
    return _planar(ctx, "planar_line")


@case("optimal-sdc", "Optimal SDC (eqs 44-46) against the general form, planar circle", minutes=1.5, robots=("planar3",))
def optimal_sdc(ctx) -> CaseResult:
    P = STUDY["planar_circle"]["sum"]
    runs = {"general": coop("planar_circle", payload=P),
            "optimal": coop("planar_circle", payload=P, law="exact-optimal")}
    ctx.say(f"  full runs: {', '.join(runs)}")
    full = dict(zip(runs, ctx.runner.map(evaluate_full, list(runs.values()))))
    g, o = full["general"], full["optimal"]
    k50 = int(round(0.05 / g.arms[0].dt))
    rows = []
    for i, side in enumerate(("left", "right")):
        ga, oa = g.arms[i], o.arms[i]
        rows += [
            Row(f"u0_general_{side}", f"|u(0)|, general form, {side}", float(np.linalg.norm(ga.u[0])),
                "N m", None, "from u_add", note="gravity + the object's share at t = 0"),
            Row(f"u0_optimal_{side}", f"|u(0)|, optimal form, {side}", float(np.linalg.norm(oa.u[0])),
                "N m", 0.0, "from zero", note=f"law {oa.law}"),
            Row(f"jump_general_{side}", f"largest input step in the first 50 ms, general, {side}",
                float(np.abs(np.diff(ga.u[:k50], axis=0)).max()), "N m", None),
            Row(f"jump_optimal_{side}", f"largest input step in the first 50 ms, optimal, {side}",
                float(np.abs(np.diff(oa.u[:k50], axis=0)).max()), "N m", None, "a jump"),
            Row(f"error_general_{side}_mm", f"peak end-effector error, general, {side}",
                ga.peak_error * 1e3, "mm", None),
            Row(f"error_optimal_{side}_mm", f"peak end-effector error, optimal, {side}",
                oa.peak_error * 1e3, "mm", None),
            Row(f"energy_ratio_{side}", f"input energy optimal / general, {side}",
                o.energy(i) / g.energy(i), "", None),
        ]
    rows.append(Row("within_bounds_optimal", "optimal form within the actuator bounds",
                    "yes" if o.within_bounds else f"no (margin {o.min_margin[0]:.3g} N m)", ""))
    fig = "optimal_sdc.png"
    plot_runs({"general": g, "optimal": o}, ctx.out / fig,
              f"planar circle, {P} kg cooperative: general SDC (22-25) vs optimal SDC (44-46)")
    return CaseResult("optimal-sdc", "Optimal SDC against the general form (planar circle)", rows, notes=[
        NOTES[0],
        "Optimal form: u_add (gravity, Coulomb, minus the object's share J^T f_e,i) becomes a state "
        "column of A, so u = -G(x) (x - x_des) with no input offset. On the circle the left arm's "
        "q3 crosses zero, where Omega = diag(u_add_j / q_j) is singular: that arm puts all of u_add "
        "in the column of the joint farthest from zero (the study's alternative); the right arm "
        "uses the diagonal form where no joint nears zero.",
        "What the study says and this shows: the optimal form starts from zero input and jumps once "
        "the error builds up; the general form starts from u_add without a jump.",
    ], details={k: v.summary() for k, v in full.items()}, figures=[fig])
