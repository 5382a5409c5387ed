"""Sweeps over the runner: fixed batches of runs, and DLCC searches in lockstep (dlcc.py)."""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

from scout_host.studies.dlcc import Search, run_searches

from .tasks import RunSpec, evaluate


@dataclass
class Ctx:
    runner: object                 # runner.Runner
    out: object                    # output directory (Path)
    quiet: bool = False
    k: int = 1                     # payloads per search per round (k-section)

    def say(self, msg: str) -> None:
        if not self.quiet:
            print(msg, file=sys.stderr, flush=True)

    def dlcc(self, named: dict, hi, tol: float, error_tol_mm: float | None = None) -> dict:
        """name -> RunSpec (payload ignored): DLCC of each, searched in lockstep; hi: the first
        guess of a failing payload (a number, or name -> number). name -> result dict
        (dlcc.Search.result() plus 'history': every evaluation's payload and margin)."""
        his = hi if isinstance(hi, dict) else {n: hi for n in named}
        searches = [Search(name=n, task=s.with_payload, lo=0.0, hi=his[n], tol=tol,
                           error_tol_mm=error_tol_mm) for n, s in named.items()]
        t0 = time.perf_counter()

        def progress(rnd, ss):
            active = [s for s in ss if not s.done]
            brackets = "; ".join(f"{s.name} [{s.lo:.4g}, {s.hi:.4g}] kg" for s in ss)
            self.say(f"  DLCC round {rnd} ({time.perf_counter() - t0:.0f} s, {len(active)} searching): "
                     f"{brackets}")

        self.say(f"  DLCC by bisection to {tol * 1e3:g} g: {', '.join(named)} on {self.runner.kind}")
        results = run_searches(searches, evaluate, self.runner.map, k=self.k, progress=progress)
        out = {}
        for s, r in zip(searches, results):
            r["history"] = [{"payload": o.payload, "passed": o.passed, "margin": o.margin,
                             "t": o.t, "arm": o.arm, "joint": o.joint + 1, "reason": o.reason,
                             "peak_error_mm": o.peak_error_mm} for o in s.history]
            out[s.name] = r
        return out


def where(res: dict | None) -> str:
    """'joint 3 (arm 1) at t = 1.386 s' from a DLCC result's first_fail / at_dlcc entry."""
    if not res:
        return "—"
    return f"joint {res['joint']} (arm {res['arm'] + 1}) at t = {res['t_s']:.3f} s"


__all__ = ["Ctx", "RunSpec", "where"]
