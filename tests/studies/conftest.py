"""Fixtures of the study tests: single-threaded BLAS (tiny Riccati solves), shared robot models,
a local Dask cluster. The robots are the session's (tests/conftest.py), by shorter names."""
import pytest

from scout_host.studies.runner import single_thread_blas

single_thread_blas()


@pytest.fixture(scope="session")
def scout(scout3):
    return scout3


@pytest.fixture(scope="session")
def planar(planar3):
    return planar3


@pytest.fixture(scope="session")
def scout_flex(scout3_flex):
    return scout3_flex


@pytest.fixture(scope="session")
def line():
    from scout_model.trajectory import load_trajectory
    return load_trajectory("line_traj")


@pytest.fixture(scope="session")
def cluster():
    """A local Dask cluster (in-process workers) for the --scheduler path; its dashboard on any
    free port (two test workers may each start one)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=":0") as c:
        yield c
