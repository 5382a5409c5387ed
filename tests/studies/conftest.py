"""Fixtures of the study tests: single-threaded BLAS (tiny Riccati solves), shared robot models,
a local Dask cluster."""
import pytest

from scout_host.studies.runner import single_thread_blas

single_thread_blas()


@pytest.fixture(scope="session")
def scout():
    from scout_codegen.model import load_robot
    return load_robot("scout3")


@pytest.fixture(scope="session")
def planar():
    from scout_codegen.model import load_robot
    return load_robot("planar3")


@pytest.fixture(scope="session")
def scout_flex():
    from scout_codegen.model import load_robot
    return load_robot("scout3_flex")


@pytest.fixture(scope="session")
def line():
    from scout_codegen.trajectory import load_trajectory
    return load_trajectory("line_traj")


@pytest.fixture(scope="session")
def cluster():
    """A local Dask cluster (in-process workers) for the --scheduler path."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as c:
        yield c
