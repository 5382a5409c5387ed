"""Accuracy of each law family against the exact SDRE (a Riccati solve at the same state).

Test sets (seeded, reproducible):
  trajectory: `samples` states of one arm on the trajectory (IK), x = x_des, gain only
              (the feedback term vanishes there);
  perturbed:  the same states with joint errors U(-0.1, 0.1) rad and velocity errors
              U(-0.5, 0.5) rad/s: x = x_des + error, the SDC matrices at x.
Metrics, per state, relative in the 2-norm (Frobenius for matrices):
  gain        |G - G_exact| / |G_exact|
  gain_vel    the same on the velocity block G[:, n:], where the state dependence lives
              (the position block is sqrt(q/r) times an orthogonal matrix for every law)
  control     |u_fb - u_fb_exact| / |u_fb_exact|, u_fb = -G(x) (x - x_des): the part of the
              control that differs between laws (u_add is the same model in every law)
Reported: median, 95th percentile and max over the set.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from scout_model.ik import joint_samples
from scout_model.laws import make_law
from scout_model.model import load_robot
from scout_model.files import write_atomic
from scout_model.trajectory import load_trajectory


def test_states(robot, traj, samples: int, seed: int):
    tr = load_trajectory(traj)
    ts = np.linspace(0.0, tr.duration, samples)
    q, qd, _ = joint_samples(robot, tr, ts, base=robot.arms[0].base)
    Xdes = np.hstack([q, qd])
    rng = np.random.default_rng(seed)
    n = robot.n
    pert = np.hstack([rng.uniform(-0.1, 0.1, (samples, n)), rng.uniform(-0.5, 0.5, (samples, n))])
    return tr, Xdes, Xdes + pert


def _stats(v) -> dict:
    v = np.asarray(v)
    return {"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "max": float(v.max())}


def evaluate(robot, law, exact, Xdes, Xmeas) -> dict:
    n = robot.n
    res = {}
    for set_name, X in (("trajectory", Xdes), ("perturbed", Xmeas)):
        g, gv, c = [], [], []
        for x, xd in zip(X, Xdes):
            Ge, G = exact.gain(x), law.gain(x)
            g.append(np.linalg.norm(G - Ge) / np.linalg.norm(Ge))
            gv.append(np.linalg.norm(G[:, n:] - Ge[:, n:]) / np.linalg.norm(Ge[:, n:]))
            if set_name == "perturbed":
                ue, u = -Ge @ (x - xd), -G @ (x - xd)
                c.append(np.linalg.norm(u - ue) / np.linalg.norm(ue))
        res[set_name] = {"gain": _stats(g), "gain_vel": _stats(gv)}
        if c:
            res[set_name]["control"] = _stats(c)
    return res


def accuracy_report(robot_name, traj, laws, out: Path, expansion="middle", samples=61, seed=1) -> dict:
    robot = load_robot(robot_name)
    tr, Xdes, Xmeas = test_states(robot, traj, samples, seed)
    exact = make_law(robot, "exact")
    rows = {}
    for name in laws:
        law = make_law(robot, name, expansion=expansion, traj=tr.path)
        rows[name] = evaluate(robot, law, exact, Xdes, Xmeas)
    report = {"robot": robot.name, "traj": tr.name, "expansion": expansion, "samples": samples,
              "seed": seed, "perturbation": {"joint_rad": 0.1, "velocity_rad_s": 0.5},
              "metric": "relative 2-norm error vs the exact SDRE, per state", "laws": rows}
    md = [f"# Law accuracy: {robot.name} on {tr.name} (PSA expansion: {expansion})", "",
          f"{samples} trajectory states; perturbed set: joint errors U(+-0.1) rad, velocity "
          f"errors U(+-0.5) rad/s, seed {seed}. Relative 2-norm error against a fresh Riccati "
          "solve at the same state. control = feedback term -G(x)(x - x_des).", "",
          "| law | gain med | gain max | vel-block med | vel-block max | control med | control p95 | control max |",
          "|---|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        p = r["perturbed"]
        md.append(f"| {name} | {p['gain']['median']:.3%} | {p['gain']['max']:.3%} | "
                  f"{p['gain_vel']['median']:.3%} | {p['gain_vel']['max']:.3%} | "
                  f"{p['control']['median']:.3%} | {p['control']['p95']:.3%} | {p['control']['max']:.3%} |")
    md += ["", "On the unperturbed trajectory states (gain only):", "",
           "| law | gain med | gain max | vel-block med | vel-block max |", "|---|---|---|---|---|"]
    for name, r in rows.items():
        t = r["trajectory"]
        md.append(f"| {name} | {t['gain']['median']:.3%} | {t['gain']['max']:.3%} | "
                  f"{t['gain_vel']['median']:.3%} | {t['gain_vel']['max']:.3%} |")
    text = "\n".join(md) + "\n"
    stem = f"accuracy-{robot.name}-{tr.name}-{expansion}"
    write_atomic(out / f"{stem}.md", text)
    write_atomic(out / f"{stem}.json", json.dumps(report, indent=2) + "\n")
    print(text)
    print(f"saved {out / (stem + '.md')} and .json")
    return report
