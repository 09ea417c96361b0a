"""An independent reference implementation of the exufinger model, for the test suite.

It uses neither Exudyn nor exufinger's model, routing or passive code: its only input is the JSON of
``exufinger params SCENARIO --json`` (see :func:`load_export`). The chain is written in joint
coordinates (:mod:`.dynamics`), the tendon paths are rebuilt from the exported path elements
(:mod:`.geometry`) and the whole is integrated with scipy (:mod:`.integrate`).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from .dynamics import Chain, PassiveTorques, Rope
from .geometry import moment_arm, path_geometry, segment_frames
from .integrate import Finger, ReferenceResult, simulate


def angle_difference_deg(ref: ReferenceResult, res) -> np.ndarray:
    """|reference - Exudyn| [deg] per common output sample and joint (``res``: an exufinger Result)."""
    n = min(len(ref.time), len(res.time))
    assert np.allclose(ref.time[:n], res.time[:n], atol=1e-9)
    exu = np.column_stack([res[f"theta_{j}_deg"][:n] for j in ("MCP", "PIP", "DIP")])
    return np.abs(ref.theta_deg[:n] - exu)


def load_export(scenario: str, overrides: list[str] = ()) -> dict:
    """The parsed JSON printed by ``exufinger params SCENARIO --json --numerics reference [--set KEY=VALUE ...]``:
    what the independent implementation verifies is the reference numerics (tests/test_numerics.py checks the
    packaged fast ones against them)."""
    args = [sys.executable, "-m", "exufinger", "params", scenario, "--json", "--numerics", "reference"]
    for item in overrides:
        args += ["--set", item]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=120, check=True)
    return json.loads(proc.stdout)


__all__ = [
    "Chain",
    "PassiveTorques",
    "Rope",
    "moment_arm",
    "path_geometry",
    "segment_frames",
    "Finger",
    "ReferenceResult",
    "simulate",
    "load_export",
    "angle_difference_deg",
]
