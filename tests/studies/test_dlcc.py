"""DLCC bisection (dlcc.py): synthetic thresholds, and an analytic one through the real engine."""
import numpy as np
import pytest

from scout_host.studies.dlcc import Search, run_searches
from scout_model.ik import scout_ik
from scout_host.studies.runner import Runner
from scout_host.studies.tasks import RunSpec, evaluate


def synthetic(threshold):
    def evaluate(p):
        m = threshold - p
        return {"peak_error_mm": [0.1 + p], "min_margin": m, "min_margin_t": 1.0,
                "min_margin_arm": 0, "min_margin_joint": 2}
    return evaluate


@pytest.mark.parametrize("k", [1, 2, 3])
@pytest.mark.parametrize("hi", [1.0, 0.1])          # 0.1: the bracket must grow first
def test_bisection_finds_a_known_threshold(k, hi):
    s = Search("synthetic", task=lambda p: p, hi=hi, tol=1e-4)
    res = run_searches([s], synthetic(0.4321), k=k)[0]
    lo_, hi_ = res["bracket_kg"]
    assert lo_ <= 0.4321 < hi_ and hi_ - lo_ <= 1e-4
    assert res["dlcc_kg"] == lo_ and res["first_fail"]["joint"] == 3
    assert res["runs"] <= 2 + 4 + k * 15                 # lo, growth, then the k-section rounds


def test_lockstep_searches_and_a_case_with_no_capacity():
    calls = []

    def mapper(fn, items):
        calls.append(len(items))
        return [fn(x) for x in items]

    ss = [Search("a", task=lambda p: ("a", p), tol=1e-3), Search("b", task=lambda p: ("b", p), tol=1e-3),
          Search("none", task=lambda p: ("none", p), tol=1e-3)]
    thr = {"a": 0.3, "b": 0.7, "none": -1.0}
    res = run_searches(ss, lambda it: synthetic(thr[it[0]])(it[1]), mapper)
    assert abs(res[0]["dlcc_kg"] - 0.3) <= 1e-3 and abs(res[1]["dlcc_kg"] - 0.7) <= 1e-3
    assert res[2]["dlcc_kg"] is None                     # even lo fails
    assert calls[0] == 3                                 # one batch carries every search


def test_error_tolerance_is_part_of_the_criterion():
    s = Search("err", task=lambda p: p, tol=1e-4, error_tol_mm=0.35)
    res = run_searches([s], synthetic(0.9))[0]           # the error 0.1 + p binds at p = 0.25
    assert abs(res["dlcc_kg"] - 0.25) <= 1e-4 and res["first_fail"]["reason"] == "error"


def hold_trajectory(tmp_path):
    p = tmp_path / "hold.toml"
    p.write_text('name = "hold"\nrobot = "scout3"\nduration = 0.04\nposition = ["0.1", "0", "0.15"]\n')
    return str(p)


def analytic_hold_dlcc(scout):
    """At rest u = g(q; m_p) (linear in m_p), bounds +-stall: the payload where a joint's
    gravity torque reaches its stall torque."""
    q = scout_ik(scout, np.array([0.1, 0.0, 0.15]) - np.asarray(scout.arms[0].base))
    g0, g1 = scout.with_payload(0.0).g(q), scout.with_payload(1.0).g(q) - scout.with_payload(0.0).g(q)
    cands = {j: (np.sign(g1[j]) * scout.u_stall[j] - g0[j]) / g1[j] for j in range(3) if abs(g1[j]) > 1e-12}
    j = min(cands, key=cands.get)
    return cands[j], j


def test_bisection_through_the_engine_finds_the_static_threshold(scout, tmp_path):
    thr, joint = analytic_hold_dlcc(scout)
    spec = RunSpec(robot="scout3", traj=hold_trajectory(tmp_path), arms=(0,), mode="alone", law="exact")
    s = Search("hold", task=spec.with_payload, hi=1.0, tol=1e-4)
    with Runner(workers=1) as r:
        res = run_searches([s], evaluate, r.map)[0]
    lo_, hi_ = res["bracket_kg"]
    assert lo_ <= thr < hi_, (thr, res)
    assert res["first_fail"]["joint"] == joint + 1
