"""The fixed-point law as the ATmega2560 runs it (simavr, firmware/bench/law_bench.c, its inline
AVR arithmetic): bit-identical to the same C compiled for the host, and within 1 % of the exact
SDRE (max relative feedback error on the accuracy set of `scout-codegen accuracy`); bit-identical
also over states far off the trajectory, where the input codes saturate and the node search
meets its thresholds."""
import ctypes
import subprocess

import numpy as np

from scout_codegen.accuracy import test_states as accuracy_states
from scout_model.model import load_robot
from scout_bench.law_bench import measure, to_units


def test_fixed_point_law_on_the_mcu(tmp_path, bridge_exe):
    robot = load_robot("scout3")
    _, Xd, Xm = accuracy_states(robot, "line_traj", 61, 1)
    r = measure(robot, "psa1g40q", Xm, Xd, tmp_path)
    assert r["calls"] == len(Xm)
    assert r["error_max"] < 0.01, r["error_max"]
    np.testing.assert_array_equal(np.array(r["u_mnm"]), host_u(r["source"], Xm, Xd, tmp_path))


def host_u(source, X, XD, tmp_path):
    """scout_law_control_q of the same C built for the host, at the same integer states."""
    so = tmp_path / "host_law.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(so), source, "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(so))
    I6, I3 = ctypes.c_int16 * 6, ctypes.c_int16 * 3
    host = []
    for x, xd in zip(to_units(X), to_units(XD)):
        u = I3()
        lib.scout_law_control_q(I6(*map(int, x)), I6(*map(int, xd)), u)
        host.append(list(u))
    return np.array(host)


def test_fixed_point_law_on_the_mcu_off_the_trajectory(tmp_path, bridge_exe):
    robot = load_robot("scout3")
    rng = np.random.default_rng(2560)
    n = 400
    U = rng.integers(-32767, 32768, size=(n, 6))
    UD = np.where(rng.random((n, 6)) < 0.5, U + rng.integers(-3000, 3001, size=(n, 6)),
                  rng.integers(-32767, 32768, size=(n, 6)))
    # the grid's node thresholds (every 0.4 rad from the limits, half a spacing on) and +-1
    T1 = np.arange(-31416 + 2000, 32767, 4000)
    T2 = np.arange(2000, 32767, 4000)
    U[:len(T1) * 3, 1] = np.repeat(T1, 3) + np.tile([-1, 0, 1], len(T1))
    U[:len(T2) * 3, 2] = np.repeat(T2, 3) + np.tile([-1, 0, 1], len(T2))
    U[::7, 3:] = 0
    UD[::5, 3:] = U[::5, 3:]
    U, UD = np.clip(U, -32767, 32767), np.clip(UD, -32767, 32767)
    scale = np.array([1e4] * 3 + [1e3] * 3)
    X, XD = U / scale, UD / scale
    r = measure(robot, "psa1g40q", X, XD, tmp_path, exact=False)
    assert r["calls"] == n
    np.testing.assert_array_equal(np.array(r["u_mnm"]), host_u(r["source"], X, XD, tmp_path))
