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

    from exufinger.fmu_tools import build_fmu

    out = tmp_path_factory.mktemp("fmu")
    return {v: build_fmu(out, fmi=v) for v in VERSIONS}


@pytest.fixture(scope="session")
def run_cache():
    cache: dict[str, ef.Result] = {}

    def get(name: str) -> ef.Result:
        if name not in cache:
            cache[name] = ef.simulate(name)
        return cache[name]

    return get
