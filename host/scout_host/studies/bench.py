"""Study benchmarks: `python -m scout_host.studies.bench [--cases a,b] [--skip-cases]`.

Writes build/bench/studies.md and studies.json:
  1. wall time of each study case (each run as `scout-host study NAME`, outputs under
     build/bench/studies/NAME);
  2. the exact SDRE per step against the generated laws per step (time of one law.control call
     at states along the case's trajectory, and the ratio);
  3. uniform against independent solve time by state size (12 .. 56 states).
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[3]
OUT = ROOT / "build" / "bench"


def law_costs(robot_name: str, traj: str, laws, ik_task="position", samples: int = 40) -> list[dict]:
    from scout_model.ik import joint_samples
    from scout_model.model import load_robot
    from scout_model.multiarm import build_law
    from scout_model.trajectory import load_trajectory
    r = load_robot(robot_name)
    tr = load_trajectory(traj)
    arm = r.arms[0]
    q, qd, _ = joint_samples(r, tr, tr.times(samples), base=arm.base, q0=arm.initial_q, task=ik_task)
    X = np.hstack([q, qd])
    rng = np.random.default_rng(0)
    Xm = X + np.hstack([rng.uniform(-0.05, 0.05, q.shape), rng.uniform(-0.2, 0.2, qd.shape)])
    out = []
    for name in laws:
        L = build_law(r, name, X[samples // 2], q)
        L.control(Xm[0], X[0])                      # warm up (lazy compilation, caches)
        t = time.perf_counter()
        for xm, xd in zip(Xm, X):
            L.control(xm, xd)
        out.append({"robot": robot_name, "law": name, "ms_per_step": 1e3 * (time.perf_counter() - t) / samples})
    ex = next(o["ms_per_step"] for o in out if o["law"] == "exact")
    for o in out:
        o["exact_over_law"] = ex / o["ms_per_step"]
    return out


def state_sizes() -> list[dict]:
    from scout_model.ik import joint_samples
    from scout_model.model import load_robot
    from scout_model.trajectory import load_trajectory

    from .timing import solve_times
    rows = []
    for name, traj, task in (("scout3", "line_traj", "position"), ("planar3", "planar_circle", "planar"),
                             ("scout3_flex", "line_traj", "position")):
        r = load_robot(name)
        tr = load_trajectory(traj)
        per = []
        for i, a in enumerate(r.arms):
            tri = _offset(tr, i) if task == "planar" else tr
            q, qd, _ = joint_samples(r, tri, tr.times(12), base=a.base, q0=a.initial_q, task=task)
            z = np.zeros_like(q)
            per.append(np.hstack([q, qd]) if r.flexible is None else np.hstack([q, q, qd, z]))
        states = [[per[i][k] for i in range(len(r.arms))] for k in range(12)]
        rows.append(dict(solve_times([r] * len(r.arms), states), robot=name))
    from .arm7 import scaling
    for s in scaling(load_robot("arm7")):
        rows.append(dict(s, robot="arm7"))
    return sorted(rows, key=lambda s: s["states"])


def _offset(tr, i):
    from scout_model.multiarm import arm_trajectory
    return arm_trajectory(tr, np.pi if i == 1 else 0.0)


def case_times(names) -> list[dict]:
    import subprocess
    import sys
    out = []
    for n in names:
        t = time.perf_counter()
        rc = subprocess.run([sys.executable, "-m", "scout_host.studies.cli", n, "--out",
                             str(OUT / "studies"), "--quiet"], cwd=ROOT, stdout=subprocess.DEVNULL).returncode
        out.append({"case": n, "wall_s": time.perf_counter() - t, "exit": rc, "load_avg": _load()})
        print(f"  case {n}: {out[-1]['wall_s']:.1f} s (exit {rc}, load {out[-1]['load_avg']})", flush=True)
    return out


def _load() -> str:
    """The 1/5/15-minute load averages: wall-clock figures on a shared machine need them beside."""
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "n/a"


def main(argv=None) -> int:
    from .cases import load_all
    from .runner import single_thread_blas
    ap = argparse.ArgumentParser(prog="python -m scout_host.studies.bench", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cases", help="comma-separated case names (default: all)")
    ap.add_argument("--skip-cases", action="store_true", help="only the law and solver timings")
    args = ap.parse_args(argv)
    single_thread_blas()
    cases = list(load_all()) if not args.cases else args.cases.split(",")
    res = {"machine": {"cpus": os.cpu_count(), "load_avg_start": _load()}}
    print("law cost per step (exact SDRE vs generated laws)", flush=True)
    res["law_costs"] = (law_costs("scout3", "line_traj", ["exact", "psa0", "psa1", "psa2", "closed"])
                        + law_costs("planar3", "planar_circle", ["exact", "psa1", "psa2"], "planar"))
    print("uniform vs independent solve time by state size", flush=True)
    res["state_sizes"] = state_sizes()
    res["cases"] = [] if args.skip_cases else case_times(cases)
    res["machine"]["load_avg_end"] = _load()
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "studies.json").write_text(json.dumps(res, indent=2) + "\n")
    (OUT / "studies.md").write_text(markdown(res))
    print(markdown(res))
    return 0 if all(c["exit"] == 0 for c in res["cases"]) else 1


def markdown(res: dict) -> str:
    mc = res["machine"]
    L = ["# Study benchmarks", "", f"`python -m scout_host.studies.bench` on {mc['cpus']} "
         "core(s), single-threaded BLAS per process; load average (1/5/15 min) "
         f"{mc.get('load_avg_start', 'n/a')} at the start, {mc.get('load_avg_end', 'n/a')} at the end "
         "(a shared machine: wall-clock figures scale with it).", "",
         "## Law cost per step: the exact SDRE against the generated laws", "",
         "| robot | law | ms per step | exact / law |", "|---|---|---|---|"]
    L += [f"| {o['robot']} | {o['law']} | {o['ms_per_step']:.3f} | {o['exact_over_law']:.1f} |"
          for o in res["law_costs"]]
    L += ["", "## Gain update: uniform against independent, by state size", "",
          "| robot | arms | states | independent (ms) | uniform (ms) | uniform / independent |",
          "|---|---|---|---|---|---|"]
    L += [f"| {s['robot']} | {s['arms']} | {s['states']} | {s['independent_ms']:.2f} | {s['uniform_ms']:.2f} "
          f"| {s['ratio']:.2f} |" for s in res["state_sizes"]]
    if res["cases"]:
        L += ["", "## Wall time of each case", "", "| case | wall (s) | exit | load avg after |",
              "|---|---|---|---|"]
        L += [f"| {c['case']} | {c['wall_s']:.1f} | {c['exit']} | {c.get('load_avg', 'n/a')} |"
              for c in res["cases"]]
    return "\n".join(L) + "\n"


if __name__ == "__main__":
    raise SystemExit(main())
