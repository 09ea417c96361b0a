"""Measure how closely Exudyn agrees with the independent reference (tests/reference) in every scenario and
write docs/verification/reference_agreement.json, from which docs/VERIFICATION.md's table is generated
(``python docs/generate.py``). tests/test_reference.py checks that the committed file still holds.

    python docs/verification/measure.py        # about 3 minutes on 2 cores
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[1] / "tests"))

import reference  # noqa: E402

import exufinger as ef  # noqa: E402
from exufinger.params import from_dict  # noqa: E402
from exufinger.simulation import scenarios  # noqa: E402

OUT = HERE / "reference_agreement.json"


def agreement(name: str) -> dict:
    """Largest |reference - Exudyn| per joint [deg] over the run, and both stop times [s]."""
    data = reference.load_export(name)
    ref, res = reference.simulate(data), ef.run_params(from_dict(data["params"]), name)
    worst = reference.angle_difference_deg(ref, res).max(axis=0)
    return {
        "max_difference_deg": {j: float(round(w, 6)) for j, w in zip(ef.JOINTS, worst)},
        "t_stop_reference": round(ref.t_stop, 6),
        "t_stop_exufinger": round(res.t_stop, 6),
    }


def main() -> int:
    rows = {}
    # the reproduction scenarios: the reference models the paper's length drive of FDS and FDP only (not the
    # muscles of the stimulation scenarios nor the extensor of flex-extend), and tests/test_reference.py checks these
    for name in scenarios.names("reproduction"):
        rows[name] = agreement(name)
        print(name, rows[name]["max_difference_deg"], file=sys.stderr)
    record = {"exufinger": ef.__version__, "scenarios": rows}
    OUT.write_text(json.dumps(record, indent=1) + "\n", encoding="utf-8")
    print(f"wrote {OUT}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
