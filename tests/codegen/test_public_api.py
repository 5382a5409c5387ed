"""Issue 2, "Public Python API (other parts and users rely on these names)": the package
exports load_robot, sdc, exact_sdre_gain and psa_law at its top level, with the methods
and signatures the issue lists."""
import numpy as np


def test_package_level_names(scout3):
    import scout_codegen
    for name in ("load_robot", "sdc", "exact_sdre_gain", "psa_law"):
        assert callable(getattr(scout_codegen, name, None)), f"scout_codegen.{name} is missing"
    r = scout_codegen.load_robot("scout3")
    for m in ("fk", "jacobian", "M", "C", "c", "g", "friction"):
        assert callable(getattr(r, m))
    assert r.n == 3
    x = np.array([-0.8, -2.4, 1.9, 0.1, -0.2, 0.3])
    A, B, u_add = scout_codegen.sdc(r, x)
    Q, R = np.diag([100.0] * 3 + [0.0] * 3), 0.01 * np.eye(3)
    G = scout_codegen.exact_sdre_gain(A, B, Q, R)
    law = scout_codegen.psa_law(r, Q, R, 1, expansion=x)
    np.testing.assert_allclose(law.gain(x), G, rtol=1e-7, atol=1e-9)
    assert law.control(x, x).shape == (3,)
