"""Long simulator checks (`pytest -m bench`, part of `make bench`). The full figures are
`python -m scout_bench.hil` (build/bench/hil.md, hil.json); these assert the claims behind them."""

import pytest

from scout_bench import hil as bench
from scout_bench import experiment as ex

pytestmark = pytest.mark.bench


def test_bench_speed_runs_behave(bridge_exe, scout_elf):
    """The speed section's runs (the default firmware at 200 and 20 Hz, the study's psa1 at
    20 Hz) each run to DONE with no overrun, and the section writes its expectations. How fast
    they ran is the bench's figure (build/bench/hil.md, 'Expected of the simulator itself'), not
    an assertion here: wall time follows whatever else the machine runs."""
    res = bench.speed(scout_elf)
    assert set(res["runs"]) == {key for key, *_ in bench.SPEED_RUNS}
    for key, r in res["runs"].items():
        assert "error" not in r, (key, r)
        assert r["done"] and r["overruns"] == 0, (key, r)
    assert [e["figure"] for e in res["expected"]] == [f for f, *_ in bench.SPEED_EXPECTED]


def test_cooperation_more_than_doubles_capacity(bridge_exe, scout_elf):
    """The study's servo numbers and speed mapping: both arms holding one object carry more
    than twice what the left arm alone carries (the closed chain braces the arms)."""
    one = ex.capacity(scout_elf, case="one", start=0.09, tol=0.01, settle=0.5, bridge=bridge_exe)
    both = ex.capacity(scout_elf, case="both", start=0.3, tol=0.01, settle=0.5, bridge=bridge_exe)
    print(f"\ncapacity: one arm {one['capacity']} kg, both arms {both['capacity']} kg")
    assert one["capacity"] and both["capacity"]
    assert both["capacity"] > 2 * one["capacity"]
