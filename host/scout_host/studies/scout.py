"""Scout cases (scout.md, "Results the study reports"): each arm alone at its DLCC, the two arms
cooperating at 0.558 kg and at their DLCC, and the flexible-joint arms at 0.5 kg."""
from __future__ import annotations

import numpy as np

from .registry import case
from .report import CaseResult, Row, plot_dlcc, plot_runs
from .sweep import where
from .tasks import RunSpec, evaluate_full

TOL = 5e-4          # kg: the bisection's final bracket (0.5 g)
LAW_NOTE = ("Law: the exact SDRE (a Riccati solve per step, the study's controller), 1 ms "
            "control period and RK4 step, ideal torque actuators clipped to the DC-motor line.")


def alone(arm: int, law: str = "exact") -> RunSpec:
    return RunSpec(robot="scout3", traj="line_traj", arms=(arm,), mode="alone", law=law)


def coop(**kw) -> RunSpec:
    kw.setdefault("robot", "scout3")
    return RunSpec(traj="line_traj", arms=(0, 1), mode="coop", **kw)


def _full(ctx, specs: dict) -> dict:
    ctx.say(f"  full runs for the figures: {', '.join(specs)}")
    return dict(zip(specs, ctx.runner.map(evaluate_full, list(specs.values()))))


@case("scout-alone", "Scout rigid: each arm alone at its DLCC (line_traj)", minutes=8, robots=("scout3",))
def scout_alone(ctx) -> CaseResult:
    named = {"left exact": alone(0), "right exact": alone(1), "left psa1": alone(0, "psa1"),
             "left wrench": RunSpec(robot="scout3", traj="line_traj", arms=(0,), mode="coop")}
    res = ctx.dlcc(named, hi=0.5, tol=TOL)
    d = res["left exact"]["dlcc_kg"]
    full = _full(ctx, {"left at DLCC": alone(0).with_payload(d),
                       "left just above": alone(0).with_payload(res["left exact"]["bracket_kg"][1])})
    at = full["left at DLCC"]
    a = at.arms[0]
    m, t, _, j = at.min_margin
    rows = [
        Row("dlcc_left", "DLCC, left arm alone", d, "kg", 0.279, digits=4,
            note="payload = point mass at the end effector, in the arm's model"),
        Row("dlcc_right", "DLCC, right arm alone", res["right exact"]["dlcc_kg"], "kg", 0.279, digits=4,
            note="mirror image of the left arm"),
        Row("dlcc_left_psa1", "DLCC, left arm, generated law psa1", res["left psa1"]["dlcc_kg"], "kg",
            0.279, digits=4, note="the law the firmware runs (PSA order 1, expanded mid-path)"),
        Row("dlcc_left_wrench", "DLCC, left arm, payload as an object wrench (OLD, m = 1)",
            res["left wrench"]["dlcc_kg"], "kg", 0.279, digits=4,
            note="cross-check of the cooperative engine: the wrench of the desired motion instead "
                 "of the payload in the model"),
        Row("peak_error_mm", "peak end-effector error at the DLCC", a.peak_error * 1e3, "mm", 2.0,
            "< 2", note="see note 1"),
        Row("peak_input_norm", "peak input norm at the DLCC", a.peak_input_norm, "N m", 0.9, "~0.9"),
        Row("binding", "actuator that binds", f"joint {j + 1} at t = {t:.3f} s", "", None, "joint 3",
            note=f"margin {m * 1e3:+.2f} mN m at the DLCC; first failing payload: "
                 f"{where(res['left exact']['first_fail'])}"),
    ]
    fig = "scout_alone.png"
    plot_runs({"at DLCC": at, "just above": full["left just above"]}, ctx.out / fig,
              f"Scout left arm alone, exact SDRE, payload {d:.4f} kg (DLCC) and just above")
    plot_dlcc(list(res.values()), ctx.out / "scout_alone_dlcc.png", "Scout arm alone: DLCC search")
    return CaseResult("scout-alone", "Scout rigid: each arm alone at its DLCC", rows, notes=[
        LAW_NOTE,
        "1: our tracking errors are far below the study's in every Scout case. The law has no "
        "M qdd_des feed-forward (eq. 53), so the error is what the feedback leaves; with Q = 100, "
        "R = 0.01 that is tens of micrometres on this light arm. The study does not state its "
        "integration step or solver; a coarse step or an unstated sensor/discretisation model "
        "would explain millimetres. We do not tune anything to reach its number.",
        "DLCC criterion: no commanded input outside its DC-motor bound at any step "
        f"(dlcc.py); bisection to {TOL * 1e3:g} g.",
    ], details={"searches": res}, figures=[fig, "scout_alone_dlcc.png"])


@case("scout-coop", "Scout rigid: two arms cooperating at 0.558 kg (OLD, Qbar = I)", minutes=0.5, robots=("scout3",))
def scout_coop(ctx) -> CaseResult:
    P = 0.558
    specs = {"OLD": coop(payload=P), "OLD uniform": coop(payload=P, structure="uniform"),
             "equal split": coop(payload=P, share="equal")}
    full = _full(ctx, specs)
    old, uni, eq = full["OLD"], full["OLD uniform"], full["equal split"]
    dq = max(float(np.abs(a.q - b.q).max()) for a, b in zip(old.arms, uni.arms))
    du = max(float(np.abs(a.u - b.u).max()) for a, b in zip(old.arms, uni.arms))
    weight = P * 9.81
    sq = old.loads.squeeze
    from scout_model.model import load_robot
    from .timing import solve_times
    r = load_robot("scout3")
    ks = np.linspace(0, len(old.arms[0].t) - 1, 30).astype(int)
    st = solve_times([r, r], [[np.r_[a.q[k], a.qd[k]] for a in old.arms] for k in ks], repeat=3)
    rows = [
        Row("peak_error_left_mm", "peak end-effector error, left", old.arms[0].peak_error * 1e3, "mm",
            0.75, note="note 1 of scout-alone"),
        Row("peak_error_right_mm", "peak end-effector error, right", old.arms[1].peak_error * 1e3, "mm",
            0.75),
        Row("peak_input_norm", "peak input norm (each arm)", max(a.peak_input_norm for a in old.arms),
            "N m", 0.84, "~0.84"),
        Row("min_margin", "smallest bound margin", old.min_margin[0], "N m", None,
            note=f"joint {old.min_margin[3] + 1} at t = {old.min_margin[1]:.3f} s"),
        Row("squeeze_peak_N", "internal (squeeze) force, peak", float(sq.max()), "N", None,
            note=f"{100 * sq.min() / weight:.0f}..{100 * sq.max() / weight:.0f} % of the object's "
                 f"weight {weight:.2f} N, along Y (control.md sec. 1: roughly 40..65 %)"),
        Row("equal_split_margin", "equal split f_e/2: smallest bound margin", eq.min_margin[0], "N m",
            None, note=f"joint {eq.min_margin[3] + 1}: the half split is at the single arm's limit "
                       "(0.279 kg each), OLD is not"),
        Row("uniform_vs_independent_dq", "uniform vs independent: max joint difference", dq, "rad",
            0.0, "same", note=f"inputs differ by at most {du:.2e} N m (eq. 26-31 vs 22-25)"),
        Row("gain_ms_independent", "gain update, independent (2 Riccati equations of 6 states)",
            st["independent_ms"], "ms", None, note="serial, median of 30 states of the run"),
        Row("gain_ms_uniform", "gain update, uniform (1 Riccati equation of 12 states)",
            st["uniform_ms"], "ms", None, note=f"{st['ratio']:.2f}x the independent; gains agree "
                                               f"to {st['max_rel_gain_difference']:.0e}"),
    ]
    fig = "scout_coop.png"
    plot_runs({"OLD": old, "equal split": eq}, ctx.out / fig,
              f"Scout cooperative, {P} kg, exact SDRE: OLD (Qbar = I) and the equal split")
    return CaseResult("scout-coop", "Scout rigid: cooperative at 0.558 kg", rows, notes=[
        LAW_NOTE,
        "OLD shares from the desired states (eq. 9 leaves measured or desired open; desired makes "
        "the shares a feed-forward the planner can precompute). The plant feels the share its law "
        "compensates (the study's model; no closed-chain constraint forces).",
        "With Qbar = I, OLD minimises the sum of all squared joint torques, the arms' own gravity "
        "included: it squeezes the object along Y, which moves torque from joint 3 onto joint 1.",
    ], details={k: v.summary() for k, v in full.items()}, figures=[fig])


@case("scout-coop-dlcc", "Scout rigid: cooperative DLCC (OLD, Qbar = I)", minutes=8, robots=("scout3",))
def scout_coop_dlcc(ctx) -> CaseResult:
    named = {"OLD exact": coop(), "equal split": coop(share="equal"), "OLD psa1": coop(law="psa1")}
    res = ctx.dlcc(named, hi=1.0, tol=TOL)
    d = res["OLD exact"]["dlcc_kg"]
    full = _full(ctx, {"at DLCC": coop(payload=d), "just above": coop(payload=res["OLD exact"]["bracket_kg"][1])})
    at = full["at DLCC"]
    m, t, i, j = at.min_margin
    rows = [
        Row("dlcc_coop", "cooperative DLCC, OLD Qbar = I", d, "kg", 0.737, digits=4),
        Row("dlcc_coop_psa1", "cooperative DLCC, generated law psa1", res["OLD psa1"]["dlcc_kg"], "kg",
            0.737, digits=4),
        Row("dlcc_equal_split", "cooperative DLCC, equal split f_e/2", res["equal split"]["dlcc_kg"], "kg",
            None, digits=4, note="twice the single arm's 0.279: the gain beyond 2x is OLD's squeeze"),
        Row("peak_error_mm", "peak end-effector error at the DLCC",
            max(a.peak_error for a in at.arms) * 1e3, "mm", 0.75, note="note 1 of scout-alone"),
        Row("peak_input_norm", "peak input norm at the DLCC", max(a.peak_input_norm for a in at.arms),
            "N m", 1.04, "~1.04"),
        Row("binding", "actuator that binds", f"joint {j + 1} at t = {t:.3f} s", "", None,
            note=f"both arms alike (mirror); margin {m * 1e3:+.2f} mN m; first failing payload: "
                 f"{where(res['OLD exact']['first_fail'])}"),
        Row("squeeze_at_dlcc_N", "internal (squeeze) force at the DLCC, peak",
            float(at.loads.squeeze.max()), "N", None,
            note="the grasp must carry it (control.md sec. 1)"),
        Row("capacity_ratio", "cooperative DLCC / single-arm DLCC", d / (res["equal split"]["dlcc_kg"] / 2),
            "", 0.737 / 0.279, note="ours: the single arm's DLCC is half the equal split's "
            "(scout-alone measures it directly)"),
    ]
    fig = "scout_coop_dlcc.png"
    plot_runs({"at DLCC": at, "just above": full["just above"]}, ctx.out / fig,
              f"Scout cooperative at the DLCC {d:.4f} kg and just above (exact SDRE, OLD)")
    plot_dlcc(list(res.values()), ctx.out / "scout_coop_dlcc_search.png", "Scout cooperative: DLCC search")
    return CaseResult("scout-coop-dlcc", "Scout rigid: cooperative DLCC", rows, notes=[
        LAW_NOTE, f"DLCC criterion: no commanded input outside its bound; bisection to {TOL * 1e3:g} g.",
        "Just above the DLCC the clipped input loses the load: the error grows by orders of "
        "magnitude (figure), so the criterion is sharp.",
    ], details={"searches": res, "at_dlcc": at.summary()}, figures=[fig, "scout_coop_dlcc_search.png"])


@case("scout-flex", "Scout flexible joints: cooperative at 0.5 kg", minutes=2, robots=("scout3_flex",))
def scout_flex(ctx) -> CaseResult:
    P = 0.5
    specs = {"deflection reference": coop(robot="scout3_flex", payload=P),
             "link reference": coop(robot="scout3_flex", payload=P, flex_reference="link")}
    full = _full(ctx, specs)
    dfl, lnk = full["deflection reference"], full["link reference"]
    rows = [
        Row("peak_error_mm", "peak end-effector error, theta_des with the spring deflection",
            max(a.peak_error for a in dfl.arms) * 1e3, "mm", 4.0, "~4", note="our default"),
        Row("peak_error_link_ref_mm", "peak end-effector error, theta_des = q_des",
            max(a.peak_error for a in lnk.arms) * 1e3, "mm", 4.0, "~4",
            note="the rotor asked to follow the link angle; the spring starts undeflected"),
        Row("min_margin", "smallest bound margin (deflection reference)", dfl.min_margin[0], "N m", None,
            note=f"joint {dfl.min_margin[3] + 1} at t = {dfl.min_margin[1]:.3f} s"),
        Row("min_margin_link_ref", "smallest bound margin (theta_des = q_des)", lnk.min_margin[0], "N m",
            None, note=f"joint {lnk.min_margin[3] + 1} at t = {lnk.min_margin[1]:.3f} s" + (
                ": the start transient touches the bound" if lnk.min_margin[0] < 0 else "")),
        Row("peak_input_norm", "peak input norm (deflection reference)",
            max(a.peak_input_norm for a in dfl.arms), "N m", None),
    ]
    fig = "scout_flex.png"
    plot_runs({"deflection ref": dfl, "theta_des = q_des": lnk}, ctx.out / fig,
              f"Scout flexible joints (J = 0.05, k = 100), cooperative {P} kg, exact SDRE")
    return CaseResult("scout-flex", "Scout flexible joints: cooperative at 0.5 kg", rows, notes=[
        LAW_NOTE + " State per arm [q; theta; qd; thetad] (12), the flexible SDC form.",
        "The study does not say what the rotor's desired angle is. With theta_des = q_des + "
        "k^-1 (h - J^T f_e) (the spring deflection that carries the desired link torque) the "
        "error is a fraction of a millimetre; with theta_des = q_des it is ~3 mm, the study's order "
        "(~4 mm), which suggests the study used the latter. Weights: the rigid case's (the study "
        "prints none for this case; scout3_flex.toml).",
    ], details={k: v.summary() for k, v in full.items()}, figures=[fig])


@case("scout-qbar-grid", "Scout cooperative DLCC over a grid of Qbar_l (Qbar_r = I)", minutes=5,
      robots=("scout3",))
def scout_qbar_grid(ctx) -> CaseResult:
    grid = (0.25, 0.5, 0.7, 1.0, 1.4, 2.0, 4.0)
    named = {f"Qbar_l = {s:g} I": coop(law="psa1", qbar_scale=(s, 1.0)) for s in grid}
    res = ctx.dlcc(named, hi=1.0, tol=2 * TOL)
    rows = [Row(f"dlcc_qbar_{s:g}".replace(".", "p"), f"cooperative DLCC, Qbar_l = {s:g} I", res[n]["dlcc_kg"],
                "kg", 0.737 if s == 1.0 else None, digits=4,
                note=f"binds: {where(res[n]['first_fail'])}") for s, n in zip(grid, named)]
    best = max(zip(grid, named), key=lambda sn: res[sn[1]]["dlcc_kg"] or 0)
    rows.append(Row("best_qbar", "best Qbar_l on the grid", f"{best[0]:g} I ({res[best[1]]['dlcc_kg']:.4f} kg)",
                    "", None, note="the arms are mirror images: a symmetric optimum is expected at I"))
    from .report import _plt
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.semilogx(grid, [res[n]["dlcc_kg"] for n in named], "o-")
    ax.axhline(0.737, color="k", ls=":", lw=1, label="study, Qbar = I")
    ax.set(xlabel="Qbar_l scale (Qbar_r = I)", ylabel="cooperative DLCC (kg)", title="Scout: DLCC over Qbar_l")
    ax.legend()
    fig.tight_layout()
    fig.savefig(ctx.out / "scout_qbar_grid.png", dpi=100)
    plt.close(fig)
    return CaseResult("scout-qbar-grid", "Scout cooperative DLCC over Qbar_l", rows, notes=[
        "Law: the generated psa1 (its DLCC brackets equal the exact SDRE's in scout-alone and "
        "scout-coop-dlcc; OLD's weights change the shares, not the law). Bisection to "
        f"{2 * TOL * 1e3:g} g; all searches advance in lockstep on the runner.",
    ], details={"searches": res}, figures=["scout_qbar_grid.png"])
