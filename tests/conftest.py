"""Shared fixtures: scenario results are computed once per test session."""

import warnings

import pytest

import exufinger as ef

warnings.filterwarnings("ignore", category=DeprecationWarning)


@pytest.fixture(scope="session")
def run_cache():
    cache: dict[str, ef.Result] = {}

    def get(name: str) -> ef.Result:
        if name not in cache:
            cache[name] = ef.simulate(name)
        return cache[name]

    return get
