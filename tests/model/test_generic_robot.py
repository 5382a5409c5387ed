"""The model derivation on descriptions that exercise what the shipped robots do not:
theta offsets, a prismatic joint in the middle, products of inertia, COM off every axis,
an oblique gravity vector and a payload — against the reference RNE and kinematics.

`generic3q` uses right-angle twists and offsets (derivation ~6 s, then cached in build/cache
by the description's hash); `generic3` uses oblique ones (30, 60 degrees, 15-degree
offsets), whose sympy derivation takes minutes, so it runs under `make bench` only.
"""
import numpy as np
import pytest

import refmodel as ref

BODY = """
[[links]]
mass = 0.6
com = [0.01, -0.02, 0.03]
inertia = [0.002, 0.003, 0.004]
inertia_products = [0.0002, -0.0001, 0.0003]

[[links]]
mass = 0.5
com = [-0.1, 0.02, -0.01]
inertia = [0.001, 0.004, 0.0045]
inertia_products = [-0.0001, 0.0002, 0.0001]

[[links]]
mass = 0.3
com = [-0.12, 0.01, 0.02]
inertia = [0.0005, 0.002, 0.0022]
inertia_products = [0.0001, 0.0, -0.0001]

[payload]
mass = 0.25

[[joints]]
name = "r1"
type = "revolute"
limits = [-3.0, 3.0]
friction = { viscous = 0.02, coulomb = 0.01, static = 0.005, stribeck_velocity = 0.02 }
actuator = { stall_torque = 5.0, no_load_speed = 3.0 }

[[joints]]
name = "p2"
type = "prismatic"
limits = [0.0, 0.4]
friction = { viscous = 0.03, coulomb = 0.01, static = 0.005, stribeck_velocity = 0.02 }
actuator = { stall_torque = 50.0, no_load_speed = 1.0 }

[[joints]]
name = "r3"
type = "revolute"
limits = [-3.0, 3.0]
friction = { viscous = 0.02, coulomb = 0.01, static = 0.005, stribeck_velocity = 0.02 }
actuator = { stall_torque = 5.0, no_load_speed = 3.0 }
"""


def description(name, rows):
    dh = "".join(f"\n[[dh]]\nd = {d}\na = {a}\nalpha_deg = {al}\ntheta_offset_deg = {off}\n"
                 for d, a, al, off in rows)
    return (f'name = "{name}"\ndescription = "test robot"\ngravity = [0.5, -1.0, -9.81]\n'
            + dh + BODY)


ROBOTS = {
    "generic3q": [(0.2, 0.05, 90.0, 90.0), (0.1, 0.3, -90.0, 180.0), (0.0, 0.25, 0.0, -90.0)],
    "generic3": [(0.2, 0.05, 30.0, 15.0), (0.1, 0.3, -90.0, 45.0), (0.0, 0.25, 60.0, -20.0)],
}


@pytest.fixture(scope="module", params=["generic3q", pytest.param("generic3", marks=pytest.mark.bench)])
def generic(request, tmp_path_factory):
    from scout_model.model import load_robot
    p = tmp_path_factory.mktemp("robots") / f"{request.param}.toml"
    p.write_text(description(request.param, ROBOTS[request.param]))
    return load_robot(p)


def test_generic_description_parsed(generic):
    s = generic.spec
    assert [j.type for j in s.joints] == ["revolute", "prismatic", "revolute"]
    assert s.payload_mass == 0.25 and generic.payload == 0.25
    assert any(r.theta_offset_deg != 0 for r in s.dh)


def test_generic_fk_and_jacobian(generic):
    s = generic.spec
    rng = np.random.default_rng(50)
    h = 1e-6
    for _ in range(5):
        q = ref.random_q(s, rng)
        np.testing.assert_allclose(generic.fk(q), ref.fk(s, q), rtol=0, atol=1e-12)
        T = ref.fk(s, q)
        J = generic.jacobian(q)
        for j, e in enumerate(np.eye(3)):
            Tp, Tm = ref.fk(s, q + h * e), ref.fk(s, q - h * e)
            np.testing.assert_allclose(J[:3, j], (Tp[:3, 3] - Tm[:3, 3]) / (2 * h), atol=1e-8)
            np.testing.assert_allclose(J[3:, j], ref.vee((Tp[:3, :3] - Tm[:3, :3]) / (2 * h) @ T[:3, :3].T),
                                       atol=1e-8)
        np.testing.assert_array_equal(J[3:, 1], 0.0)         # prismatic: no rotation


def test_generic_dynamics_match_newton_euler(generic):
    s = generic.spec
    rng = np.random.default_rng(51)
    for payload in (0.25, 0.0, 1.2):
        r = generic.with_payload(payload)
        for _ in range(5):
            q, qd = ref.random_q(s, rng), rng.uniform(-1.5, 1.5, 3)
            M = r.M(q)
            assert ref.rel_err(M, ref.mass_matrix(s, q, payload)) < 1e-9
            assert np.linalg.eigvalsh(M).min() > 0
            assert ref.rel_err(r.c(q, qd), ref.coriolis(s, q, qd, payload)) < 1e-9
            assert ref.rel_err(r.g(q), ref.gravity_torque(s, q, payload)) < 1e-9
            assert ref.rel_err(r.C(q, qd), ref.christoffel(s, q, qd, payload)) < 1e-7
            grad = np.array([(ref.potential(s, q + 1e-6 * e, payload) - ref.potential(s, q - 1e-6 * e, payload))
                             / 2e-6 for e in np.eye(3)])
            assert ref.rel_err(r.g(q), grad) < 1e-7
