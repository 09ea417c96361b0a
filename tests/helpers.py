"""Small pieces shared by several test modules."""

import math
from pathlib import Path

import numpy as np

import exufinger as ef
from exufinger.cosim.engine import FingerCoSim
from exufinger.model import routing

PAPER_TENDONS = ("FDS", "FDP")
"""The tendons of the paper preset (tests/test_params.py checks that they are the packaged ones)."""


def angles_deg(result: ef.Result) -> np.ndarray:
    """Joint angles (MCP, PIP, DIP) [deg] of a library result, one row per sample."""
    return np.column_stack([result[f"theta_{j}_deg"] for j in ef.JOINTS])


def hyperextension_limit_deg(params: ef.Params, joint: str = "MCP") -> float:
    """The joint angle [deg] at which the first tendon's sheave wrap there reaches the upper limit of the
    routing's range (checked: just inside it the routing monitor passes)."""
    i = ef.JOINTS.index(joint)
    crossing = [t for t in routing.palmar_tendons(params) if joint in params.tendon[t].crossed()]
    wrap0 = max(routing.reeving(params, t, np.zeros(3)).wraps[joint] for t in crossing)
    limit = math.degrees(wrap0 - routing.WRAP_RANGE[1])
    angles = np.zeros(3)
    angles[i] = math.radians(limit + 0.01)
    assert routing.RoutingMonitor(params).check(angles) is None  # just inside
    return limit


def on_reference(overrides: dict | None = None) -> dict:
    """``overrides`` on top of the reference numerics (``ef.NUMERICS["reference"]``). A test that compares one
    numerical choice with another starts from them, so that the packaged (fast) numerics do not put the same
    choice on both sides."""
    return {**ef.NUMERICS["reference"], **(overrides or {})}


def force_steps(params: ef.Params, n: int, forces) -> np.ndarray:
    """A :class:`FingerCoSim` in force drive over ``n`` communication steps of 1 ms, commanded
    ``forces(t)`` -> {tendon: N} at each step start; per step the joint angles (MCP, PIP, DIP) [deg] and
    the tensions (FDS, FDP) [N] after it."""
    cosim = FingerCoSim(params, drive="force")
    out = []
    for k in range(n):
        t = k * 1e-3
        for tendon, f in forces(t).items():
            cosim.set_input(f"force_{tendon}", f)
        cosim.do_step(t, 1e-3)
        out.append(
            [math.degrees(cosim.outputs[f"theta_{j}"]) for j in ef.JOINTS]
            + [cosim.outputs[f"tension_{tn}"] for tn in PAPER_TENDONS]
        )
    return np.array(out)


DOCS = Path(__file__).resolve().parents[1] / "docs"


def doc_text(name: str) -> str:
    """docs/NAME (or README.md) with every run of white space made one space, so that a sentence matches however
    the page wraps it."""
    path = DOCS.parent / name if name == "README.md" else DOCS / name
    return " ".join(path.read_text(encoding="utf-8").split())


def assert_documented(name: str, *texts: str) -> None:
    """Each of ``texts`` (a measured number with the words around it, formatted as the page types it) is in
    docs/NAME: a change of the model that moves the number fails here instead of leaving the page stale."""
    page = doc_text(name)
    missing = [t for t in texts if " ".join(t.split()) not in page]
    assert not missing, f"docs/{name} no longer says what was measured; it should say: {missing}"


def sci(value: float, digits: int = 1) -> str:
    """``value`` in the docs' short scientific notation: 3e-4, 1.8e-3 (``digits`` significant digits)."""
    mantissa, exponent = f"{value:.{digits - 1}e}".split("e")
    return f"{mantissa}e{int(exponent)}"
