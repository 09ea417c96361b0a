"""The population run docs/POPULATION.md reports: writes docs/population/population.json, from which
docs/generate.py makes the page's tables.

It is ``examples/population.py`` (``run(n=300, seed=2002)``) with its statistics, the nominal finger and the
first fingers' designs and results recorded, so that tests/test_doc_numbers.py can check the record against the
sampler and re-simulate recorded fingers.

    python docs/population.py         # under a minute as one process
"""

from __future__ import annotations

import importlib.util
import json
import sys
import time
from pathlib import Path
from types import ModuleType
from typing import Any

from exufinger.params import JOINTS

ROOT = Path(__file__).resolve().parent.parent
OUT = ROOT / "docs" / "population" / "population.json"
N, SEED, KEPT, NUMERICS = 300, 2002, 3, "fast"
"""Fingers, numpy seed, how many of the first fingers the record keeps in full, and the numerics."""


def example() -> ModuleType:
    """examples/population.py as a module."""
    spec = importlib.util.spec_from_file_location("population_example", ROOT / "examples" / "population.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def record(n: int = N, seed: int = SEED, workers: int = 1) -> dict[str, Any]:
    """Run the population and return the record population.json holds."""
    population = example()
    res = population.run(n=n, seed=seed, workers=workers, numerics=NUMERICS, progress=True)
    return {
        "n": n,
        "seed": seed,
        "scenario": "fig6-passive",
        "numerics": NUMERICS,
        "nominal": {"change_deg": res.nominal.change_deg(), "t_stop": res.nominal.t_stop},
        "stats": res.stats,
        "fingers": [
            {
                "index": i,
                "design": res.design[i],
                "change_deg": {j: row[f"change_{j}_deg"] for j in JOINTS},
                "t_stop": row["t_stop"],
                "stop_reason": row["stop_reason"],
            }
            for i, row in enumerate(res.table.rows[:KEPT])
        ],
    }


def main() -> int:
    t0 = time.perf_counter()
    rec = record()
    from exufinger.simulation.files import write_atomic

    write_atomic(OUT, json.dumps(rec, indent=2) + "\n")
    print(f"wrote {OUT} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
