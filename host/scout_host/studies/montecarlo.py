"""Monte-Carlo study: Scout's left arm alone on line_traj under sensor noise and parameter error
(uncertainty.py), with the distribution of tracking error, peak input and bound margin at a
payload, the success rate there, and the DLCC shift by noise level and by parameter error."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from .registry import case
from .report import CaseResult, Row
from .tasks import RunSpec, evaluate, evaluate_full
from .uncertainty import Uncertainty, angle_sigma, plant

PAYLOAD = 0.279            # kg: the study's single-arm DLCC (ours nominally 0.2808)
PARAMS = dict(mass_sigma=0.05, inertia_sigma=0.10, friction_sigma=0.20, payload_sigma=0.02)
NOISE_LEVELS = (0.05, 0.1, 0.2)     # x the description's pot noise, for the DLCC shift
LAW = "psa1"


def sample(seed: int, noise: float = 0.0, params: bool = False, payload: float = PAYLOAD,
           duration: float | None = None) -> RunSpec:
    u = Uncertainty(seed=seed, noise_scale=noise, **(PARAMS if params else {}))
    return RunSpec(robot="scout3", traj="line_traj", arms=(0,), mode="alone", payload=payload, law=LAW,
                   duration=duration, uncertainty=u)


def _stats(vals) -> dict:
    v = np.asarray([x for x in vals if x is not None], float)
    if not len(v):
        return {"n": 0}
    p5, p50, p95 = np.percentile(v, [5, 50, 95])
    return {"n": int(len(v)), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
            "min": float(v.min()), "p5": float(p5), "median": float(p50), "p95": float(p95),
            "max": float(v.max())}


def _rms_deviation(run, nominal) -> tuple[float, float]:
    a, b = run.arms[0], nominal.arms[0]
    return float(np.sqrt(np.mean((a.q - b.q) ** 2))), float(np.sqrt(np.mean((a.u - b.u) ** 2)))


def montecarlo(ctx, n: int = 50, dlcc_seeds: int = 8, duration: float | None = None,
               tol: float = 2e-3) -> CaseResult:
    groups = {"parameter error": dict(params=True), "sensor noise": dict(noise=1.0),
              "both": dict(noise=1.0, params=True)}
    specs = [sample(s, duration=duration, **kw) for kw in groups.values() for s in range(n)]
    from scout_model.model import load_robot
    robot = load_robot("scout3")
    plant(robot, Uncertainty(seed=0, **PARAMS), 0)   # derive the model's link parts before the pool forks
    ctx.say(f"  {len(specs)} Monte-Carlo runs at {PAYLOAD} kg on {ctx.runner.kind}")
    out = ctx.runner.map(evaluate, specs)
    per = {g: out[k * n:(k + 1) * n] for k, g in enumerate(groups)}
    stats = {}
    for g, res in per.items():
        ok = [r for r in res if r is not None]
        stats[g] = {"runs": n, "diverged": n - len(ok),
                    "success_rate": sum(r["within_bounds"] for r in ok) / n,
                    "peak_error_mm": _stats(r["peak_error_mm"][0] for r in ok),
                    "peak_input_norm": _stats(r["peak_input_norm"][0] for r in ok),
                    "min_margin": _stats(r["min_margin"] for r in ok)}

    # DLCC shift: the nominal search, then per seed with parameter error or a noise level
    named = {"nominal": replace(sample(0, duration=duration), uncertainty=None)}
    named.update({f"params seed {s}": sample(s, params=True, duration=duration) for s in range(dlcc_seeds)})
    for lv in NOISE_LEVELS:
        named.update({f"noise x{lv:g} seed {s}": sample(s, noise=lv, duration=duration)
                      for s in range(dlcc_seeds)})
    srch = ctx.dlcc(named, hi=0.5, tol=tol)
    nom = srch["nominal"]["dlcc_kg"]
    dl = {"parameter error": _stats(srch[f"params seed {s}"]["dlcc_kg"] for s in range(dlcc_seeds))}
    none_found = {}
    for lv in NOISE_LEVELS:
        vals = [srch[f"noise x{lv:g} seed {s}"]["dlcc_kg"] for s in range(dlcc_seeds)]
        dl[f"noise x{lv:g}"] = _stats(vals)
        none_found[lv] = sum(v is None for v in vals)

    # linear response: deviation from the nominal run per unit noise (fixed seed, small sigmas)
    lin = {"nominal": replace(sample(0, payload=0.2, duration=duration), uncertainty=None)}  # within bounds
    lin.update({f"x{lv:g}": sample(0, noise=lv, payload=0.2, duration=duration) for lv in NOISE_LEVELS})
    full = dict(zip(lin, ctx.runner.map(evaluate_full, list(lin.values()))))
    dev = {k: _rms_deviation(full[k], full["nominal"]) for k in lin if k != "nominal"}
    spread = {}
    for j, what in ((0, "q"), (1, "u")):
        per_sigma = [dev[f"x{lv:g}"][j] / lv for lv in NOISE_LEVELS]
        spread[what] = (per_sigma, (max(per_sigma) - min(per_sigma)) / np.mean(per_sigma))

    sq = angle_sigma(robot, Uncertainty(seed=0, noise_scale=1.0))
    rows = []
    for g in groups:
        st = stats[g]
        pe, pi, mm = st["peak_error_mm"], st["peak_input_norm"], st["min_margin"]
        key = g.replace(" ", "_")
        rows += [
            Row(f"success_{key}", f"{g}: runs within the bounds at {PAYLOAD} kg", 100 * st["success_rate"],
                "%", None, note=f"{n} seeds; {st['diverged']} diverged"),
            Row(f"peak_error_{key}_mm", f"{g}: peak end-effector error, median [5 %, 95 %]",
                pe.get("median"), "mm", 2.0, "< 2", note=f"[{pe.get('p5', 0):.3g}, {pe.get('p95', 0):.3g}] mm"),
            Row(f"peak_input_{key}", f"{g}: peak input norm, median [5 %, 95 %]", pi.get("median"), "N m",
                0.9, "~0.9", note=f"[{pi.get('p5', 0):.3g}, {pi.get('p95', 0):.3g}] N m"),
            Row(f"min_margin_{key}", f"{g}: smallest bound margin, median [5 %, 95 %]", mm.get("median"),
                "N m", None, note=f"[{mm.get('p5', 0):.3g}, {mm.get('p95', 0):.3g}] N m"),
        ]
    rows.append(Row("dlcc_nominal", "DLCC, nominal (no noise, no error)", nom, "kg", 0.279, digits=4,
                    note=f"bisection to {tol * 1e3:g} g, law {LAW}"))
    for g, st in dl.items():
        lv = float(g[7:]) if g.startswith("noise x") else None
        note = (f"{dlcc_seeds} seeds, range [{st.get('min', float('nan')):.4g}, "
                f"{st.get('max', float('nan')):.4g}] kg" if st["n"] else f"{dlcc_seeds} seeds")
        if lv is not None:
            note += f"; sigma_q = {1e3 * lv * sq.max():.3g} mrad"
            if none_found[lv]:
                note += f"; {none_found[lv]} seed(s) fail even with no payload"
        rows.append(Row(f"dlcc_{g.replace(' ', '_').replace('.', 'p')}", f"DLCC, {g}: mean",
                        st.get("mean"), "kg", None, digits=4, note=note))
        if st["n"] and nom:
            rows.append(Row(f"dlcc_shift_{g.replace(' ', '_').replace('.', 'p')}_pct",
                            f"DLCC shift, {g}: mean", 100 * (st["mean"] / nom - 1), "%", None))
    lv_txt = ", ".join(f"x{lv:g}" for lv in NOISE_LEVELS)
    rows += [
        Row("noise_linearity_u_spread", f"input deviation per unit noise, spread over {lv_txt}",
            100 * spread["u"][1], "%", 0.0, "linear", note="RMS |u - u_nominal| / noise scale at 0.2 kg, "
            "seed 0: " + ", ".join(f"{v:.4g}" for v in spread["u"][0]) + " N m"),
        Row("noise_linearity_q_spread", f"joint deviation per unit noise, spread over {lv_txt}",
            100 * spread["q"][1], "%", 0.0, "linear", note="RMS |q - q_nominal| / noise scale: "
            + ", ".join(f"{v:.3g}" for v in spread["q"][0]) + " rad; see the note on friction"),
    ]
    fig = "scout_montecarlo.png"
    _plot(per, srch, named, nom, dlcc_seeds, ctx.out / fig)
    notes = [
        f"Left arm alone on line_traj, law {LAW} (the firmware's; its DLCC equals the exact SDRE's "
        "in scout-alone), 1 ms control period and RK4 step. Seeds 0..N-1, the same seeds in every "
        "group (common random numbers); a seed fixes the draws wherever the run executes.",
        f"Sensor noise x1: the description's pot noise_v / gain over sqrt(4) (ADC oversampling) = "
        f"{1e3 * sq.max():.3g} mrad on each angle; velocity noise = the firmware's filtered "
        "difference (tau 20 ms) of that angle noise (uncertainty.py). The law sees the noisy state; "
        "the plant, the bounds and the error use the true one.",
        "Parameter error (the plant vs the description the law was built from): relative Gaussian "
        f"sigma {PARAMS['mass_sigma']:.0%} on each link mass, {PARAMS['inertia_sigma']:.0%} on each "
        f"link inertia, {PARAMS['friction_sigma']:.0%} on each joint's friction coefficients, "
        f"{PARAMS['payload_sigma']:.0%} on the payload (clipped at 3 sigma). Chosen, not from the study.",
        "What the noise rows show: with Q = 100, R = 0.01 the position gain is sqrt(q/r) = 100 N m/rad, "
        "so angle noise reaches the commanded torque almost undamped (the linear-response rows give "
        "the RMS input noise per unit noise scale, at x1 about 0.13 N m). The strict criterion (no "
        "command outside its bound at any 1 ms step) then fails at the study's payload with the "
        "description's full noise, and the DLCC falls roughly in proportion to the noise level "
        "(rows 'DLCC shift'). The study's DLCC is a noise-free number. Parameter error of this size "
        "moves the DLCC both ways by a few percent, and about half the plants pass at a payload "
        "equal to the nominal DLCC, as expected.",
        "Linear response (a check of the noise path): for a fixed seed the injected noise scales "
        "with its sigma, so the input's deviation from the nominal run does too (to a fraction of a "
        "percent). The joints' deviation is linear only to a few percent: the plant's Coulomb "
        "friction sgn(qd) is not smooth at rest, and the arm starts at rest.",
    ]
    details = {"groups": stats, "dlcc": {"nominal": nom, **dl}, "searches": srch,
               "noise_linearity": {"levels": list(NOISE_LEVELS), "rms_dq_rad": {k: v[0] for k, v in dev.items()},
                                   "rms_du_Nm": {k: v[1] for k, v in dev.items()}, "payload": 0.2},
               "settings": {"n": n, "dlcc_seeds": dlcc_seeds, "payload": PAYLOAD, "law": LAW, **PARAMS,
                            "angle_sigma_rad_x1": sq.tolist(), "duration": duration}}
    return CaseResult("scout-montecarlo", "Scout arm alone: Monte-Carlo over sensor noise and parameter "
                      "error", rows, notes=notes, details=details, figures=[fig])


def _plot(per, srch, named, nom, dlcc_seeds, path) -> None:
    from .report import _plt
    plt = _plt()
    fig, ax = plt.subplots(1, 3, figsize=(14, 4))
    ok = {g: [r for r in res if r is not None] for g, res in per.items()}
    for a, key, label in ((ax[0], "peak_error_mm", "peak end-effector error (mm)"),
                          (ax[1], "peak_input_norm", "peak input norm (N m)")):
        vals = {g: [r[key][0] for r in rs] for g, rs in ok.items()}
        allv = [v for vs in vals.values() for v in vs if v > 0]
        if allv:        # log bins: a failing run loses the load, its error is orders larger
            bins = np.logspace(np.log10(min(allv)), np.log10(max(allv)), 30)
            for k, (g, vs) in enumerate(vals.items()):
                a.hist(vs, bins=bins, histtype="step", lw=1.5, color=f"C{k}", label=g)
            a.set_xscale("log")
        a.set(xlabel=label, ylabel="runs", title=f"at {PAYLOAD} kg")
    labels = ["params"] + [f"noise x{lv:g}" for lv in NOISE_LEVELS]
    for k, lab in enumerate(labels):
        vals = [srch[f"{lab} seed {s}"]["dlcc_kg"] for s in range(dlcc_seeds)]
        ax[2].plot([k] * len(vals), [0.0 if v is None else v for v in vals], "o", color=f"C{k}", alpha=0.7)
    if nom:
        ax[2].axhline(nom, color="k", ls=":", lw=1, label="nominal")
    ax[2].set_xticks(range(len(labels)), labels)
    ax[2].set(ylabel="DLCC (kg)", title="DLCC per seed")
    for a in ax:
        a.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


@case("scout-montecarlo", "Scout arm alone: Monte-Carlo over sensor noise and parameter error",
      minutes=12, robots=("scout3",))
def scout_montecarlo(ctx) -> CaseResult:
    return montecarlo(ctx)
