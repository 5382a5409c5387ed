"""The compiled (C) model's accelerations against the numpy model's forward dynamics."""
import numpy as np
import pytest

from scout_model.compiled import compiled_dynamics
from scout_model.model import load_robot


@pytest.mark.parametrize("name", ["scout3", "planar3"])
def test_compiled_accel_matches_model(name):
    r = load_robot(name)
    cd = compiled_dynamics(r)
    rng = np.random.default_rng(5)
    for payload in (0.0, 0.3):
        rp = r.with_payload(payload)
        for _ in range(50):
            q, qd, tau = rng.uniform(-2, 2, (3, r.n))
            ref = rp.forward_dynamics(q, qd, tau)
            assert np.allclose(cd.accel(q, qd, tau, payload), ref, rtol=1e-10, atol=1e-10)
        Q, QD, T = rng.uniform(-2, 2, (3, 2, r.n))
        many = cd.accel_many(Q, QD, T, [payload, payload])
        assert np.allclose(many[1], rp.forward_dynamics(Q[1], QD[1], T[1]), rtol=1e-10, atol=1e-10)
