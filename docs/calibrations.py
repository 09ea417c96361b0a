"""The calibrations docs/REPRODUCTION.md compares, and what each predicts: writes
docs/calibration/calibrations.json, from which docs/generate.py makes the page's calibration tables.

Each case is one ``exufinger calibrate`` (the library function :func:`exufinger.studies.calibrate.calibrate`)
with its overrides, followed by the length-drive rows of the reproduction (the ``reproduction`` scenario
group, :func:`exufinger.studies.reproduce.build_rows`) with the arms it found.

    python docs/calibrations.py       # under a minute
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from exufinger.params import Params, default_params, with_overrides
from exufinger.simulation import scenarios
from exufinger.simulation.files import write_atomic
from exufinger.simulation.runner import simulate
from exufinger.studies.calibrate import DEFAULT_FIT, FREE, calibrate, parse_order, with_arms
from exufinger.studies.reproduce import build_rows

OUT = Path(__file__).resolve().parent / "calibration" / "calibrations.json"

KINEMATIC_START = {
    ("FDS", "MCP"): 0.0135,
    ("FDS", "PIP"): 0.0082,
    ("FDP", "MCP"): 0.0095,
    ("FDP", "PIP"): 0.0094,
    ("FDP", "DIP"): 0.0054,
}
"""The kinematic estimate [m] the Fig. 5 + Fig. 6 fit starts from (from the Ketchum start it stops in a worse
minimum, because the ropes go slack and taut)."""

CASES: dict[str, dict[str, Any]] = {
    "relative, paper": {"overrides": {}},
    "relative, damping": {"overrides": {"passive.history_sign": "damping"}},
    "own, paper": {"overrides": {"passive.static_argument": "own"}},
    "own, damping": {"overrides": {"passive.static_argument": "own", "passive.history_sign": "damping"}},
    "ordered": {"overrides": {}, "orders": ["FDP.PIP>FDS.PIP"]},
    "fig5 and fig6": {"overrides": {}, "fit": ["fig6-passive", "fig5-no-passive"], "start": KINEMATIC_START},
}
"""Name -> the calibration: ``overrides`` of the packaged defaults (the readings of eq. 1), ``orders``
(``--order``), ``fit`` (``--fit``, default Fig. 6) and ``start`` (default Ketchum et al. 1978)."""


def case_params(case: dict[str, Any], arms: dict[str, dict[str, float]] | None = None) -> Params:
    """The parameters of a case, with ``arms`` [m] (tendon -> joint -> arm) if given."""
    params = with_overrides(default_params(), case["overrides"])
    if arms is None:
        return params
    return with_arms(params, [arms[t][j] for t, j in FREE])


def predictions(params: Params) -> list[dict[str, Any]]:
    """The length-drive rows of the reproduction with these parameters."""
    res = {name: simulate(name, params=params) for name in scenarios.names("reproduction")}
    return [row.to_json() for row in build_rows(res)]


def fitted_to(case: dict[str, Any]) -> tuple[str, ...]:
    """The scenarios a case is fitted to (``--fit``; default: what the packaged defaults were fitted to)."""
    return tuple(case.get("fit", DEFAULT_FIT))


def run_case(case: dict[str, Any]) -> dict[str, Any]:
    """One calibration and its predictions, as the record calibrations.json holds per case."""
    fit = calibrate(
        case_params(case),
        scenarios=fitted_to(case),
        start=case.get("start"),
        orders=tuple(parse_order(o) for o in case.get("orders", ())),
    ).to_dict()
    rows = predictions(case_params(case, fit["arms_m"]))
    return {
        "overrides": case["overrides"],
        "fit": list(fitted_to(case)),
        "order_constraints": fit["orders"],  # constraint -> whether the fit holds it
        **{k: fit[k] for k in ("arms_m", "at_bound", "at_stop", "nfev")},
        "rows": rows,
    }


def main() -> int:
    t0 = time.perf_counter()
    record = {}
    for name, case in CASES.items():
        record[name] = run_case(case)
        passed = sum(r["pass"] for r in record[name]["rows"])
        elapsed = time.perf_counter() - t0
        print(f"{name}: {passed} of {len(record[name]['rows'])} rows ({elapsed:.0f} s)", file=sys.stderr)
    write_atomic(OUT, json.dumps(record, indent=2) + "\n")
    print(f"wrote {OUT}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
