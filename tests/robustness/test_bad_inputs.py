"""The bad-input catalogue (scout_bench.robustness.bad_inputs): every case gives exactly its
catalogued error and exit status, writes nothing and, offline, starts no simulator (nothing
sent); the parameter cases on the simulated firmware leave its parameter table as it was."""
import pytest

from scout_bench.robustness.bad_inputs import CASES, check_case, param_table

OFFLINE = [c for c in CASES if not c.needs_robot]
ROBOT = [c for c in CASES if c.needs_robot]


@pytest.mark.parametrize("case", OFFLINE, ids=[c.name for c in OFFLINE])
def test_offline_case(case, tmp_path, firmware_build):
    assert check_case(case, tmp_path) == []


def test_robot_cases_change_nothing(sim_pty, tmp_path):
    before = param_table(sim_pty.port)
    problems = {}
    for k, case in enumerate(ROBOT):
        d = tmp_path / f"{k}"
        d.mkdir()
        problems[case.name] = check_case(case, d, sim_pty.port)
    after = param_table(sim_pty.port)
    assert problems == {c.name: [] for c in ROBOT}
    assert after == before and len(before) == 70


def test_the_catalogue_covers_every_kind_of_input():
    kinds = {c.category for c in CASES}
    assert kinds == {"trajectory file", "unreachable point", "command line", "robot description",
                     "parameter value", "firmware image"}
    assert len({c.name for c in CASES}) == len(CASES)
