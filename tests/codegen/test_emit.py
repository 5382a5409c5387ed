"""Emitted C and Python laws against the numeric law (scipy Lyapunov recursion / sqrtm), and
the emission's determinism and AVR build."""
import ctypes
import importlib.util
import shutil
import subprocess

import numpy as np
import pytest

from scout_codegen.emit import build_program, description_digest, emit_c, emit_python
from scout_model.laws import make_law
from scout_model.model import load_robot
from scout_codegen.program import op_counts

LAWS = ["psa0", "psa1", "psa2", "closed", "psa1x4", "psa1g40", "psa1g40q"]
# The fixed-point unit quantises its tables and activations to Q15: it is held to the float law
# within the encoding's resolution, and its Python mirror to the C unit.
TOL = {"psa1g40q": 2e-3}
COULOMB_TABLE_ERROR = 6e-5     # N m: the units' Stribeck table (emit.COULOMB_POINTS) vs exp


@pytest.fixture(scope="module")
def scout():
    return load_robot("scout3")


@pytest.fixture(scope="module")
def emitted(scout, tmp_path_factory):
    out = {}
    for name in LAWS:
        lp = build_program(scout, name)
        d = tmp_path_factory.mktemp(name)
        h, c = emit_c(lp, "0" * 64)
        (d / "scout_law.h").write_text(h)
        (d / "scout_law.c").write_text(c)
        (d / "law.py").write_text(emit_python(lp, "0" * 64))
        out[name] = (lp, d)
    return out


def random_states(k, seed=0):
    """States around the workspace of line_traj, with velocities and tracking errors."""
    rng = np.random.default_rng(seed)
    q = np.array([-0.8, -2.3, 1.8]) + rng.uniform(-0.5, 0.5, (k, 3))
    x = np.hstack([q, rng.uniform(-1.5, 1.5, (k, 3))])
    xd = x + np.hstack([rng.uniform(-0.1, 0.1, (k, 3)), rng.uniform(-0.5, 0.5, (k, 3))])
    return x, xd


@pytest.mark.parametrize("name", LAWS)
def test_c_matches_numeric_law(scout, emitted, name):
    lp, d = emitted[name]
    so = d / "law.so"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-shared", "-fPIC",
                    "-o", str(so), str(d / "scout_law.c"), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    law = make_law(scout, name)
    X, XD = random_states(1000)
    F6, F3 = ctypes.c_float * 6, ctypes.c_float * 3
    worst = 0.0
    for x, xd in zip(X, XD):
        u = F3()
        lib.scout_law_control(F6(*x), F6(*xd), u)
        ref = law.control(x, xd)
        worst = max(worst, np.max(np.abs(np.array(u[:]) - ref)) / np.max(np.abs(ref)))
    tol = TOL.get(name, 1e-4)
    assert worst < tol, f"{name}: C vs numeric law max relative difference {worst:.2e}"


@pytest.mark.parametrize("name", LAWS)
def test_python_emission_matches_numeric_law(scout, emitted, name):
    lp, d = emitted[name]
    spec = importlib.util.spec_from_file_location(f"law_{name}", d / "law.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    law = make_law(scout, name)
    X, XD = random_states(200, seed=3)
    rtol = TOL.get(name, 1e-9)
    for x, xd in zip(X, XD):
        ref = law.control(x, xd)
        assert np.max(np.abs(np.array(mod.control(list(x), list(xd))) - ref)) <= \
            rtol * np.max(np.abs(ref)) + COULOMB_TABLE_ERROR
        Gref = law.gain(x)
        assert np.max(np.abs(np.array(mod.gain(list(x))) - Gref)) <= rtol * np.max(np.abs(Gref)) + 1e-11


def test_emission_is_deterministic(scout):
    a = emit_c(build_program(scout, "psa1"), description_digest(scout, "psa1", {}))
    b = emit_c(build_program(scout, "psa1"), description_digest(scout, "psa1", {}))
    assert a == b


def test_op_count_of_a_known_expression():
    import sympy as sp
    x, y, z = sp.symbols("x y z")
    c = op_counts([x * y + z, sp.sin(x) / y, x ** 3])
    assert (c["mul"], c["add"], c["div"], c["sin"]) == (3, 1, 1, 1)


@pytest.mark.skipif(shutil.which("avr-gcc") is None, reason="avr-gcc missing")
def test_avr_build_of_emitted_law(emitted, tmp_path):
    lp, d = emitted["psa1"]
    obj = tmp_path / "law.o"
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-Os", "-std=c99", "-Wall", "-Wextra", "-Werror",
                    "-c", "-o", str(obj), str(d / "scout_law.c")], check=True)
    out = subprocess.run(["avr-size", str(obj)], capture_output=True, text=True, check=True).stdout
    text = int(out.splitlines()[1].split()[0])
    assert 0 < text < 64 * 1024      # fits the ATmega2560's flash with room for the firmware


def test_coulomb_table_against_the_friction_law(scout, emitted):
    lp, d = emitted["psa1"]
    spec = importlib.util.spec_from_file_location("law_coulomb", d / "law.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    v = np.linspace(-1.0, 1.0, 20001)
    ref = scout.friction_coulomb(np.column_stack([v, v, v]))[:, 0]
    got = np.array([mod.scout_coulomb_0(x) for x in v])
    assert np.max(np.abs(got - ref)) < COULOMB_TABLE_ERROR
    assert mod.scout_coulomb_0(0.0) == 0.0 and mod.scout_coulomb_0(0.3) > 0 > mod.scout_coulomb_0(-0.3)


@pytest.mark.parametrize("name", ["psa1", "psa1g40q"])
def test_uadd_is_the_law_without_feedback(scout, emitted, name):
    """scout_law_uadd equals g(q) + Coulomb(qd_des) of the model, and the law at zero error."""
    lp, d = emitted[name]
    so = d / "law_uadd.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(so), str(d / "scout_law.c"),
                    "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    F6, F3 = ctypes.c_float * 6, ctypes.c_float * 3
    X, XD = random_states(100, seed=7)
    for x, xd in zip(X, XD):
        u = F3()
        lib.scout_law_uadd(F6(*x), F6(*xd), u)
        ref = scout.g(x[:3]) + scout.friction_coulomb(xd[3:])
        assert np.max(np.abs(np.array(u[:]) - ref)) < 1e-5 * np.max(np.abs(ref)) + COULOMB_TABLE_ERROR


def _units(x):
    """A state in the firmware's integer units (1e-4 rad, 1e-3 rad/s), and back in SI."""
    q = [int(round(v * 1e4)) for v in x[:3]] + [int(round(v * 1e3)) for v in x[3:]]
    return q, np.array(q[:3], float) * 1e-4, np.array(q[3:], float) * 1e-3


@pytest.mark.parametrize("name", ["psa1", "closed", "psa1g40q"])
def test_integer_entry_matches_numeric_law(scout, emitted, name):
    """scout_law_control_q (the firmware's entry: integer units in, 1e-3 N m out) against the
    numeric law at the same (quantised) state: within the float law's tolerance (the Q15
    encoding's for the fixed-point unit) plus the milli-N m rounding."""
    lp, d = emitted[name]
    so = d / "law_q.so"
    subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", "-O2", "-shared", "-fPIC",
                    "-o", str(so), str(d / "scout_law.c"), "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    law = make_law(scout, name)
    I6, I3 = ctypes.c_int16 * 6, ctypes.c_int16 * 3
    X, XD = random_states(500, seed=11)
    tol = {"psa1g40q": 4e-3}.get(name, 1e-4)
    for x, xd in zip(X, XD):
        xi, q, qd = _units(x)
        xdi, qdes, qddes = _units(xd)
        u = I3()
        lib.scout_law_control_q(I6(*xi), I6(*xdi), u)
        ref = law.control(np.concatenate([q, qd]), np.concatenate([qdes, qddes]))
        assert np.max(np.abs(np.array(u[:]) * 1e-3 - ref)) <= \
            tol * np.max(np.abs(ref)) + 0.5e-3 + COULOMB_TABLE_ERROR


def test_integer_uadd_is_the_model(scout, emitted):
    """The fixed-point unit at zero tracking error is g(q) + Coulomb(qd_des) of the model (its
    cosine table and Stribeck table in integers) to within 1e-3 N m."""
    lp, d = emitted["psa1g40q"]
    so = d / "law_q0.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(so), str(d / "scout_law.c"),
                    "-lm"], check=True)
    lib = ctypes.CDLL(str(so))
    I6, I3 = ctypes.c_int16 * 6, ctypes.c_int16 * 3
    rng = np.random.default_rng(5)
    for _ in range(2000):
        x = np.concatenate([rng.uniform(-3.1, 3.1, 3), rng.uniform(-2.0, 2.0, 3)])
        xi, q, qd = _units(x)
        u = I3()
        lib.scout_law_control_q(I6(*xi), I6(*xi), u)
        ref = scout.g(q) + scout.friction_coulomb(qd)
        assert np.max(np.abs(np.array(u[:]) * 1e-3 - ref)) <= 1.0e-3, (x, u[:], ref)
