"""Shared fixtures: scenario results are computed once per test session."""

import tempfile
import warnings

import pytest

import exufinger as ef

warnings.filterwarnings("ignore", category=DeprecationWarning)


def pytest_configure(config):
    # hypothesis writes caches (e.g. unicode data) below its home directory, ./.hypothesis by default
    from hypothesis.configuration import set_hypothesis_home_dir

    set_hypothesis_home_dir(tempfile.mkdtemp(prefix="exufinger-hypothesis-"))


@pytest.fixture(scope="session")
def fmus(tmp_path_factory):
    """The finger FMU as ``exufinger fmu build`` makes it, per FMI version (fmi_slave.VERSIONS)."""
    from fmi_slave import VERSIONS

    from exufinger.cosim.tools import build_fmu

    out = tmp_path_factory.mktemp("fmu")
    return {v: build_fmu(out, fmi=v) for v in VERSIONS}


def _cached(numerics):
    cache: dict[str, ef.Result] = {}

    def get(name: str) -> ef.Result:
        if name not in cache:
            cache[name] = ef.simulate(name, numerics=numerics)
        return cache[name]

    return get


@pytest.fixture(scope="session")
def run_cache():
    """``run_cache(name)``: ``ef.simulate(name)`` on the packaged defaults (the fast numerics), run once."""
    return _cached(None)


@pytest.fixture(scope="session")
def reference_cache():
    """``reference_cache(name)``: ``ef.simulate(name, numerics="reference")``, run once: what the verification
    against independent implementations and the fast numerics are checked on."""
    return _cached("reference")


@pytest.fixture(scope="session")
def reference(fmus):
    """fmpy's run of each finger FMU to hosts.STOP at 1 ms with the stop request off: what every other master must
    give (tests/test_fmu_hosts.py, tests/test_fmu_masters.py)."""
    from fmpy import simulate_fmu
    from hosts import STOP

    return {
        v: simulate_fmu(str(path), stop_time=STOP, output_interval=1e-3, start_values={"stop_at_angle": False})
        for v, path in fmus.items()
    }
