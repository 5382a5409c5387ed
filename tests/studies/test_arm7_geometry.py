"""arm7.toml's D-H reading: the study's stated initial joints put the four end effectors at one
point, the helix's start, only with d2 = 0.1 m (the printed 0.5 leaves them 0.70 m apart).
Forward kinematics straight from the description (kinematics.frames), not the compiled model,
so this stays fast on a machine without the model cache."""
import numpy as np
import sympy as sp

from scout_model.kinematics import frames
from scout_model.robot import load_spec
from scout_model.trajectory import load_trajectory


def ee_world(spec):
    out = []
    for arm in spec.arms:
        T = frames(spec, [sp.Float(v) for v in arm.initial_q])[-1]
        out.append(np.array(T[:3, 3], dtype=float).ravel() + np.asarray(arm.base))
    return np.array(out)


def test_stated_joints_meet_at_the_helix_start():
    spec = load_spec("arm7")
    assert spec.dh[1].d == 0.1
    P = ee_world(spec)
    assert np.ptp(P, axis=0).max() < 1e-3                 # 4-digit rounding of the stated joints
    start = load_trajectory("helix7").position(0.0)
    np.testing.assert_allclose(P.mean(axis=0), start, atol=1e-3)


def test_the_printed_d2_does_not(tmp_path):
    text = load_spec("arm7").path
    src = open(text).read().replace("d = 0.1\n", "d = 0.5\n", 1)
    p = tmp_path / "arm7_printed.toml"
    p.write_text(src)
    P = ee_world(load_spec(p))
    assert np.ptp(P, axis=0).max() > 0.6
