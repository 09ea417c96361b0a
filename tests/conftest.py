"""Shared fixtures: scenario results are computed once per test session."""

import fcntl
import os
import pickle
import tempfile
import warnings
from pathlib import Path

import pytest

import exufinger as ef

warnings.filterwarnings("ignore", category=DeprecationWarning)


_outcomes: dict[str, str] = {}
"""Outcome of each case of the adversarial catalogue (tests/adversarial): here, not in its folder's conftest,
so that the hooks also run in the pytest-xdist controller, which loads no conftest below this one."""


def pytest_runtest_logreport(report):
    if "adversarial/" not in report.nodeid.replace("\\", "/"):
        return
    if report.when == "call" or report.outcome != "passed":
        previous = _outcomes.get(report.nodeid)
        if previous in (None, "passed"):  # a failure in setup, call or teardown counts
            _outcomes[report.nodeid] = report.outcome


def pytest_terminal_summary(terminalreporter):
    """The adversarial catalogue: how many of its cases held (tests/adversarial/conftest.py)."""
    if not _outcomes:
        return
    held = sum(o == "passed" for o in _outcomes.values())
    failed = sum(o == "failed" for o in _outcomes.values())
    skipped = sum(o == "skipped" for o in _outcomes.values())
    terminalreporter.write_line(
        f"adversarial catalogue: {len(_outcomes)} cases, {held} held, {failed} failed, {skipped} skipped"
    )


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


def _cached(numerics, shared: Path | None):
    """``get(name)``: ``ef.simulate(name, numerics=numerics)``, run once per session. With ``shared`` (a folder
    all pytest-xdist workers of the session see) run once for all workers: the first to need a result
    computes it under a file lock and leaves it there pickled, without ``meta["model"]`` (Exudyn objects do
    not pickle)."""
    cache: dict[str, ef.Result] = {}

    def get(name: str) -> ef.Result:
        if name in cache:
            return cache[name]
        if shared is None:
            cache[name] = ef.simulate(name, numerics=numerics)
            return cache[name]
        path = shared / f"{numerics or 'default'}-{name}.pickle"
        with open(path.with_suffix(".lock"), "w") as lock:
            fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes
            if path.exists():
                cache[name] = pickle.loads(path.read_bytes())
            else:
                result = ef.simulate(name, numerics=numerics)
                result.meta.pop("model", None)
                partial = path.with_suffix(".partial")
                partial.write_bytes(pickle.dumps(result))
                partial.replace(path)
                cache[name] = result
        return cache[name]

    return get


def _shared_folder(tmp_path_factory) -> Path | None:
    """The folder the pytest-xdist workers of this session share (None without xdist)."""
    if "PYTEST_XDIST_WORKER" not in os.environ:
        return None
    folder = tmp_path_factory.getbasetemp().parent / "shared-runs"
    folder.mkdir(exist_ok=True)
    return folder


@pytest.fixture(scope="session")
def run_cache(tmp_path_factory):
    """``run_cache(name)``: ``ef.simulate(name)`` on the packaged defaults (the fast numerics), run once."""
    return _cached(None, _shared_folder(tmp_path_factory))


@pytest.fixture(scope="session")
def reference_cache(tmp_path_factory):
    """``reference_cache(name)``: ``ef.simulate(name, numerics="reference")``, run once: what the verification
    against independent implementations and the fast numerics are checked on."""
    return _cached("reference", _shared_folder(tmp_path_factory))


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
