"""The fixed-point law as the ATmega2560 runs it (simavr, firmware/bench/law_bench.c, its inline
AVR multiply-accumulate): bit-identical to the same C compiled for the host, and within 1 % of
the exact SDRE (max relative feedback error on the accuracy set of `scout-codegen accuracy`)."""
import ctypes
import subprocess

import numpy as np

from scout_codegen.accuracy import test_states as accuracy_states
from scout_codegen.model import load_robot
from scout_hil.law_bench import measure, to_units


def test_fixed_point_law_on_the_mcu(tmp_path, bridge_exe):
    robot = load_robot("scout3")
    _, Xd, Xm = accuracy_states(robot, "line_traj", 61, 1)
    r = measure(robot, "psa1g40q", Xm, Xd, tmp_path)
    assert r["calls"] == len(Xm)
    assert r["error_max"] < 0.01, r["error_max"]
    so = tmp_path / "host_law.so"
    subprocess.run(["gcc", "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(so), r["source"], "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(so))
    I6, I3 = ctypes.c_int16 * 6, ctypes.c_int16 * 3
    host = []
    for x, xd in zip(to_units(Xm), to_units(Xd)):
        u = I3()
        lib.scout_law_control_q(I6(*map(int, x)), I6(*map(int, xd)), u)
        host.append(list(u))
    np.testing.assert_array_equal(np.array(r["u_mnm"]), np.array(host))
