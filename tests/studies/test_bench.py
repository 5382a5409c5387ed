"""`make bench` (pytest -m bench): the study benchmarks, written to build/bench/studies.md/.json."""
import pytest


@pytest.mark.bench
def test_study_benchmarks():
    from scout_host.studies.bench import main
    assert main([]) == 0
