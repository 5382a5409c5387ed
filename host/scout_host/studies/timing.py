"""Serial timings of the gain computation: independent (one Riccati equation per arm) versus
uniform (one for the stacked system), at states along a trajectory."""
from __future__ import annotations

import time

import numpy as np

from scout_model.laws import ExactSDRE
from scout_model.multiarm import UniformSDRE


def solve_times(robots, states: list, repeat: int = 1) -> dict:
    """states: a list of per-arm state lists [x_1, ..., x_m]. Median seconds per gain update
    (all arms) for each structure, and the largest difference of the two gains."""
    from .runner import single_thread_blas
    single_thread_blas()
    laws = [ExactSDRE(r) for r in robots]
    U = UniformSDRE(robots)
    ti, tu, diff = [], [], 0.0
    for xs in states:
        for _ in range(repeat):
            t = time.perf_counter()
            Gs = [L.gain(x) for L, x in zip(laws, xs)]
            ti.append(time.perf_counter() - t)
            t = time.perf_counter()
            Gu = U.gain(xs)
            tu.append(time.perf_counter() - t)
        # the uniform gain is the permuted block diagonal of the independent ones
        from scipy.linalg import block_diag
        Gbd = block_diag(*Gs)[:, U.idx]
        diff = max(diff, float(np.abs(Gbd - Gu).max() / max(1.0, np.abs(Gbd).max())))
    return {"states": int(sum(r.nx for r in robots)), "arms": len(robots),
            "independent_ms": 1e3 * float(np.median(ti)), "uniform_ms": 1e3 * float(np.median(tu)),
            "ratio": float(np.median(tu) / np.median(ti)), "max_rel_gain_difference": diff,
            "samples": len(ti)}
