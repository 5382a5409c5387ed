"""Monte-Carlo runs (uncertainty.py, montecarlo.py): the perturbed plant is the perturbed
description's own model; zero noise and zero error reproduce the nominal run exactly; the response
to small noise and small parameter error is linear in sigma; the noise has the standard deviations
physics says; seeded runs are identical inline, on the pool and on Dask."""
import dataclasses
import json

import numpy as np
import pytest

from scout_model.model import Robot, perturbed_robot
from scout_host.studies.runner import Runner
from scout_host.studies.tasks import RunSpec, evaluate, run
from scout_host.studies.uncertainty import Uncertainty, angle_sigma, sensor_noise, velocity_estimate


def alone(payload=0.0, duration=0.5, u=None):
    return RunSpec(robot="scout3", traj="line_traj", arms=(0,), mode="alone", payload=payload, law="psa1",
                   duration=duration, uncertainty=u)


def test_perturbed_plant_equals_a_fresh_derivation_of_the_perturbed_description(scout):
    a, b, f = [1.05, 0.9, 1.1], [1.2, 0.8, 1.0], [1.3, 0.7, 1.0]
    p = perturbed_robot(scout, a, b, f, payload=0.3)
    assert [ln.mass for ln in p.spec.links] == pytest.approx([ln.mass * s for ln, s in zip(scout.spec.links, a)])
    assert p.spec.joints[0].friction.viscous == pytest.approx(1.3 * scout.spec.joints[0].friction.viscous)
    assert p.spec.digest != scout.spec.digest and scout.M(np.zeros(3)) is not None
    # reference: the sympy derivation run from scratch on the perturbed description
    ref = Robot(dataclasses.replace(p.spec, digest=p.spec.digest + "-fresh-derivation"), 0.3)
    rng = np.random.default_rng(1)
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
        assert np.allclose(p.M(q), ref.M(q), atol=1e-14, rtol=0)
        assert np.allclose(p.C(q, qd), ref.C(q, qd), atol=1e-14, rtol=0)
        assert np.allclose(p.g(q), ref.g(q), atol=1e-13, rtol=0)
        assert np.array_equal(p.friction(qd), ref.friction(qd))
        assert not np.allclose(p.M(q), scout.with_payload(0.3).M(q))     # it did change
    with pytest.raises(ValueError, match="mass_scale"):
        perturbed_robot(scout, [1.0, -1.0, 1.0])


def test_zero_noise_and_zero_error_reproduce_the_nominal_run_exactly(scout):
    nominal = run(alone(0.25))
    zero = run(alone(0.25, u=Uncertainty(seed=7)))
    for k in ("q", "qd", "u", "u_lo", "u_hi"):
        assert np.array_equal(getattr(zero.arms[0], k), getattr(nominal.arms[0], k)), k


def test_noise_has_the_standard_deviations_physics_gives(scout):
    u = Uncertainty(seed=0, noise_scale=1.0)
    sq = angle_sigma(scout, u)
    pot = scout.joints[0].pot
    assert sq[0] == pytest.approx(pot.noise_v / pot.gain / 2.0)        # 4 readings averaged
    nz = sensor_noise(scout, u, 0, 20000, 1e-3)
    assert nz[:, :3].std(axis=0) == pytest.approx(sq, rel=0.03)
    # the filtered difference of white noise: var = (a/dt)^2 s^2 * 2 / (2 - a), a = dt / (tau + dt)
    dt, tau, s = 1e-3, 0.02, 1.0
    a = dt / (tau + dt)
    w = np.random.default_rng(5).standard_normal((200000, 1)) * s
    v = velocity_estimate(w, dt, tau)
    assert v[1000:].std() == pytest.approx(a / dt * s * np.sqrt(2 / (2 - a)), rel=0.03)
    assert velocity_estimate(w[:5], dt, 0.0)[1:, 0] == pytest.approx(np.diff(w[:5, 0]) / dt)
    with pytest.raises(ValueError, match="mass_sigma"):
        Uncertainty(seed=0, mass_sigma=0.5).check()


def test_response_to_small_noise_and_small_parameter_error_is_linear_in_sigma(scout):
    nominal = run(alone(duration=1.0))

    def dev(u):
        r = run(alone(duration=1.0, u=u))
        a, b = r.arms[0], nominal.arms[0]
        return np.sqrt(np.mean((a.u - b.u) ** 2)), np.sqrt(np.mean((a.q - b.q) ** 2))

    du1, dq1 = dev(Uncertainty(seed=3, noise_scale=0.1))
    du2, dq2 = dev(Uncertainty(seed=3, noise_scale=0.2))
    assert du2 / du1 == pytest.approx(2.0, rel=0.01)      # the injected noise passes linearly
    assert dq2 / dq1 == pytest.approx(2.0, rel=0.1)       # Coulomb sgn(qd) at rest: a few %
    pe = dict(mass_sigma=0.025, inertia_sigma=0.05, friction_sigma=0.1)
    du1, dq1 = dev(Uncertainty(seed=3, **pe))
    du2, dq2 = dev(Uncertainty(seed=3, **{k: 2 * v for k, v in pe.items()}))
    assert du2 / du1 == pytest.approx(2.0, rel=0.03) and dq2 / dq1 == pytest.approx(2.0, rel=0.03)


def test_seeded_runs_are_the_same_inline_on_the_pool_and_on_dask(cluster, scout):
    u = dict(noise_scale=0.5, mass_sigma=0.05, inertia_sigma=0.1, friction_sigma=0.2, payload_sigma=0.02)
    items = [alone(0.2, 0.2, Uncertainty(seed=s, **u)) for s in (0, 1, 0)]
    outs = []
    for kw in ({"workers": 1}, {"workers": 2}, {"scheduler": cluster.scheduler_address}):
        with Runner(**kw) as r:
            res = r.map(evaluate, items)
        for d in res:
            d.pop("gain_ms_per_step")                  # wall-clock
        outs.append(res)
    assert outs[0] == outs[1] == outs[2]
    assert outs[0][0] == outs[0][2] and outs[0][0] != outs[0][1]     # same seed, same numbers


def test_montecarlo_case_writes_its_table_json_and_figure(tmp_path, scout):
    from scout_host.studies.montecarlo import montecarlo
    from scout_host.studies.sweep import Ctx
    with Runner(workers=1) as r:
        res = montecarlo(Ctx(runner=r, out=tmp_path, quiet=True), n=2, dlcc_seeds=1, duration=0.2)
    res.write(tmp_path)
    js = json.loads((tmp_path / "results.json").read_text())
    rows = js["rows"]
    for g in ("parameter_error", "sensor_noise", "both"):
        assert 0 <= rows[f"success_{g}"]["ours"] <= 100
    assert rows["dlcc_nominal"]["study"] == 0.279 and rows["dlcc_nominal"]["ours"] > 0
    assert js["details"]["groups"]["both"]["runs"] == 2
    assert rows["noise_linearity_u_spread"]["ours"] < 2.0
    assert (tmp_path / "scout_montecarlo.png").stat().st_size > 0
    assert "Monte-Carlo" in (tmp_path / "table.md").read_text()
