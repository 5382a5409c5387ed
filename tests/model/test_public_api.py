"""The public Python API (other parts and users rely on these names): scout_model exports
load_robot, sdc, exact_sdre_gain and psa_law at its top level, with the methods and signatures
users call; scout_codegen, where they first lived, still gives the same objects."""
import numpy as np
import pytest

import scout_codegen
import scout_model


@pytest.mark.parametrize("name", ["load_robot", "sdc", "exact_sdre_gain", "psa_law"])
def test_old_import_path_is_the_same_object(name):
    assert getattr(scout_codegen, name) is getattr(scout_model, name)


def test_package_level_names(scout3):
    for name in ("load_robot", "sdc", "exact_sdre_gain", "psa_law"):
        assert callable(getattr(scout_model, name, None)), f"scout_model.{name} is missing"
    r = scout_model.load_robot("scout3")
    for m in ("fk", "jacobian", "M", "C", "c", "g", "friction"):
        assert callable(getattr(r, m))
    assert r.n == 3
    x = np.array([-0.8, -2.4, 1.9, 0.1, -0.2, 0.3])
    A, B, u_add = scout_model.sdc(r, x)
    Q, R = np.diag([100.0] * 3 + [0.0] * 3), 0.01 * np.eye(3)
    G = scout_model.exact_sdre_gain(A, B, Q, R)
    law = scout_model.psa_law(r, Q, R, 1, expansion=x)
    np.testing.assert_allclose(law.gain(x), G, rtol=1e-7, atol=1e-9)
    assert law.control(x, x).shape == (3,)
