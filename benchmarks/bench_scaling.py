"""How the cost grows: with simulated time, with the size of a sweep, and with the workers of a sweep.

:func:`scaling` measures, on the packaged fast numerics (symbolic user functions, moment-arm ropes wherever
the routing allows them, adaptive steps):

- ``simulated_time``: one ``flex-extend`` run (force drive, physiological preset) to ``t_end`` of a quarter,
  a half and all of its 2.5 s: wall time, and wall time per simulated second;
- ``sweep_size``: sweeps of 2, 4, 8 and 16 Fig. 6 points (FDS speed 3.3 to 3.5 cm/s) on 1 worker (in process)
  and 2 workers (a multiprocessing pool): wall time and simulations per second; and the share of a whole
  16-point serial sweep (checking the points, running them, writing sweep.csv, .json and .png, as
  ``exufinger sweep --out DIR`` does) spent outside the simulations (outside ``runner.run_params``, timed
  within the sweep), the median over ``repeat`` sweeps.

Every figure is the fastest of ``repeat``.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

from exufinger.params import NUMERICS

FAST = NUMERICS["fast"]
"""The numerics of the scaling runs: the packaged fast ones (exufinger.params.NUMERICS)."""


def _fastest(repeat: int, run: Any) -> float:
    walls = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        run()
        walls.append(time.perf_counter() - t0)
    return min(walls)


def scaling(repeat: int = 3, quick: bool = False) -> dict[str, Any]:
    """The ``scaling`` section of run.py (see the module docstring)."""
    import exufinger as ef
    from exufinger.simulation import runner
    from exufinger.studies.sweep import grid_design, linspace_values, sweep

    run_params = runner.run_params

    out: dict[str, Any] = {"numerics": FAST, "repeat": repeat}
    rows = []
    scenario = ef.scenario_params("flex-extend")  # (the scenario sets t_end: shortened on its parameters)
    for fraction in (0.25, 0.5) if quick else (0.25, 0.5, 1.0):
        t_end = 2.5 * fraction
        params = ef.with_overrides(scenario, {"simulation.t_end": t_end})
        wall = _fastest(repeat, lambda p=params: ef.run_params(p, "flex-extend"))
        rows.append({"simulated_s": t_end, "wall_s": wall, "wall_per_simulated_s": wall / t_end})
    out["simulated_time"] = {"scenario": "flex-extend", "rows": rows}
    base = ef.with_overrides(ef.default_params(), FAST)
    single = _fastest(repeat, lambda: ef.simulate("fig6-passive", params=base))
    sizes = (2, 4) if quick else (2, 4, 8, 16)
    sweeps = []
    for n in sizes:
        design = grid_design({"tendon.FDS.speed": linspace_values(0.033, 0.035, n)})
        for workers in (1, 2):
            runs = [sweep(design, "fig6-passive", params=base, workers=workers) for _ in range(repeat)]
            best = min(runs, key=lambda r: r.wall_time)
            sweeps.append(
                {"points": n, "workers": workers, "wall_s": best.wall_time, "simulations_per_s": best.throughput}
            )
    largest = max(sizes)
    design = grid_design({"tendon.FDS.speed": linspace_values(0.033, 0.035, largest)})
    inside = [0.0]

    def whole_sweep() -> None:  # as `exufinger sweep --out DIR` does it: check the points, run, write the files
        with tempfile.TemporaryDirectory(prefix="exufinger-bench-scaling-") as tmp:
            sweep(design, "fig6-passive", params=base, workers=1).write(Path(tmp) / "s")

    def timed_run_params(*args: Any, **kwargs: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return run_params(*args, **kwargs)
        finally:
            inside[0] += time.perf_counter() - t0

    # the time inside the simulations is measured within the sweep itself (the serial sweep runs each point
    # through runner.run_params in this process), so that both see the same machine speed: single runs timed
    # apart from the sweep moved the share by more than the share itself on a machine whose speed swings
    wholes, shares = [], []
    runner.run_params = timed_run_params
    try:
        for _ in range(repeat):
            inside[0] = 0.0
            wholes.append(_fastest(1, whole_sweep))
            shares.append(1.0 - inside[0] / wholes[-1])
    finally:
        runner.run_params = run_params
    out["sweep_size"] = {
        "scenario": "fig6-passive",
        "single_run_s": single,
        "rows": sweeps,
        "outside_points": largest,
        "whole_serial_sweep_s": min(wholes),
        "outside_share_rounds": [round(v, 4) for v in shares],
        "outside_share_serial": sorted(shares)[len(shares) // 2],
    }
    return out
