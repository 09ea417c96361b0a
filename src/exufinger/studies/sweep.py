"""``exufinger sweep``: parameter studies over any parameter, run through ``exudyn.processing.ParameterVariation``.

A design is a list of points, each a dict of dotted parameter keys (``tendon.FDS.speed``) and values: a full
grid (:func:`grid_design`) or random samples (:func:`random_design`, or any list you build, e.g. the
population study of examples/population.py). ParameterVariation distributes the points' indices over a
multiprocessing pool (``workers`` > 1), over MPI ranks (``mpi=True``, started as
``mpiexec -n K python -m mpi4py.futures -m exufinger.cli.app sweep ... --mpi``: K - 1 workers) or runs them
in this process. Indices rather than the values go through ParameterVariation so that one design can mix
numbers, strings and booleans and need not be a grid. Every point is validated before anything runs.

The result is one table, one row per point: the point's values, then the stop time [s], stop reason,
net change and final angle of each joint [deg], the largest tension of each rope [N] and, for a point whose
simulation failed, the error.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from exufinger.params import JOINTS, ParameterError, Params, default_params, parse_value
from exufinger.simulation import interrupts, scenarios
from exufinger.simulation.files import ResultFolder, save_figure, write_atomic

SCHEMA = "exufinger-sweep/1"
OUTPUT_PATTERNS = ("sweep.csv", "sweep.json", "sweep.png")
"""The files of a sweep's output folder (the folder is replaced as a whole)."""


def metric_units(tendons: tuple[str, ...]) -> dict[str, str]:
    """The columns every sweep row has after the point's own values, with their units, for ``tendons``."""
    return {
        "t_stop": "s",
        "stop_reason": "",
        **{f"change_{j}_deg": "deg" for j in JOINTS},
        **{f"final_{j}_deg": "deg" for j in JOINTS},
        **{f"max_tension_{t}": "N" for t in tendons},
        "error": "",
    }


# ----------------------------------------------------------------------------------------------
# designs


def linspace_values(lo: float, hi: float, n: int) -> list[float]:
    """``n`` evenly spaced values from ``lo`` to ``hi`` inclusive."""
    if n < 1:
        raise ParameterError([f"grid: number of values must be at least 1, got {n}"])
    return [float(v) for v in np.linspace(lo, hi, n)]


MAX_POINTS = 100_000
"""Most points a sweep may have (a grid's product of counts, or random samples): about a day of runs on 2 cores."""


def grid_design(values: Mapping[str, Sequence[Any]]) -> list[dict[str, Any]]:
    """Every combination of ``values`` (key -> list of values); the first key varies slowest. Raises
    ParameterError for more than :data:`MAX_POINTS` points."""
    keys = list(values)
    size = math.prod(len(values[k]) for k in keys)
    if size > MAX_POINTS:
        raise ParameterError(
            [
                f"sweep grid: {size} points ({' x '.join(str(len(values[k])) for k in keys)}), more than "
                f"the {MAX_POINTS} a sweep may have: use fewer values or --random samples"
            ]
        )
    return [dict(zip(keys, combo)) for combo in itertools.product(*(values[k] for k in keys))]


def random_design(ranges: Mapping[str, tuple[float, float]], n: int, seed: int = 0) -> list[dict[str, float]]:
    """``n`` points, each key drawn uniformly from its ``(low, high)`` range (numpy generator ``seed``)."""
    if n < 1:
        raise ParameterError([f"random: number of samples must be at least 1, got {n}"])
    rng = np.random.default_rng(seed)
    columns = {k: rng.uniform(lo, hi, n) for k, (lo, hi) in ranges.items()}
    return [{k: float(columns[k][i]) for k in ranges} for i in range(n)]


# ----------------------------------------------------------------------------------------------
# running


def _metrics(result) -> dict[str, Any]:
    final, change = result.angles_deg(-1), result.change_deg()
    row: dict[str, Any] = {"t_stop": result.t_stop, "stop_reason": result.stop_reason}
    row.update({f"change_{j}_deg": change[j] for j in JOINTS})
    row.update({f"final_{j}_deg": final[j] for j in JOINTS})
    # a slack rope's regularization (a tiny negative force) as 0, as in `exufinger run`
    row.update({f"max_tension_{t}": max(0.0, float(np.max(result[f"tension_{t}"]))) for t in result.tendons})
    row["error"] = ""
    return row


def _failed(message: str, tendons: tuple[str, ...]) -> dict[str, Any]:
    row: dict[str, Any] = {k: math.nan for k in metric_units(tendons)}
    row.update(stop_reason="error", error=message)
    return row


def run_point(task: Mapping[str, Any]) -> dict[str, Any]:
    """ParameterVariation's parameter function: simulate point ``task['point']`` of the design in
    ``task['functionData']`` and return its row. Top level so that worker processes can import it."""
    from exufinger.model.build import SimulationError
    from exufinger.model.symbolic import release
    from exufinger.simulation.runner import run_params, scenario_params

    interrupts.in_worker()  # in a pool worker: ignore SIGINT, end with the parent
    data = task["functionData"]
    index = int(task["point"])
    point = data["design"][index]
    row: dict[str, Any] = {"index": index, **point}
    try:
        checked = data.get("checked")  # the serial sweep's points as _check_design resolved them
        if checked is not None:
            params = checked[index]
        else:
            params = scenario_params(data["scenario"], data["base"], {**data["overrides"], **point})
        result = run_params(params, data["scenario"])
        row.update(_metrics(result))
        release(result.meta["model"].mbs)
    except SimulationError as exc:
        row.update(_failed(str(exc), data["base"].tendons))
    return row


@dataclass
class SweepResult:
    """The table of a sweep: ``rows`` (one dict per point), the varied ``keys`` and how it ran."""

    scenario: str
    keys: list[str]
    rows: list[dict[str, Any]]
    workers: int
    backend: str
    """'serial', 'multiprocessing' or 'mpi'."""
    wall_time: float
    """[s] for all simulations, validation excluded."""
    meta: dict[str, Any] = field(default_factory=dict)
    tendons: tuple[str, ...] = ()
    """The tendons of the swept parameters (a ``max_tension_<tendon>`` column each)."""

    @property
    def units(self) -> dict[str, str]:
        """The metric columns and their units (:func:`metric_units`)."""
        return metric_units(self.tendons)

    @property
    def throughput(self) -> float:
        """Simulations per second."""
        return len(self.rows) / self.wall_time if self.wall_time > 0 else math.inf

    def column(self, name: str) -> np.ndarray:
        return np.array([row[name] for row in self.rows])

    def failed(self) -> list[dict[str, Any]]:
        return [row for row in self.rows if row["error"]]

    def to_json_dict(self) -> dict[str, Any]:
        return {
            "schema": SCHEMA,
            "scenario": self.scenario,
            "keys": self.keys,
            "workers": self.workers,
            "backend": self.backend,
            "wall_time_s": round(self.wall_time, 4),
            "simulations_per_s": round(self.throughput, 4),
            "units": self.units,
            **self.meta,
            "rows": [{k: _json_value(v) for k, v in row.items()} for row in self.rows],
        }

    def to_json(self, path: str | Path) -> Path:
        return write_atomic(path, json.dumps(self.to_json_dict(), indent=1) + "\n")

    def to_csv(self, path: str | Path) -> Path:
        """One row per point: index, the varied keys, then the metrics of :attr:`units` (units in the header)."""
        units = self.units
        names = ["index"] + self.keys + list(units)
        header = ",".join(f"{n} [{units[n]}]" if units.get(n) else n for n in names)
        lines = [header] + [",".join(_csv_cell(row[n]) for n in names) for row in self.rows]
        return write_atomic(path, "\n".join(lines) + "\n")

    def plot(self, path: str | Path) -> Path:
        """Net change of each joint [deg] against each varied key (one panel per key), as PNG."""
        # a Figure without pyplot: no backend is chosen or changed for the caller
        from matplotlib.figure import Figure

        keys = self.keys or ["index"]
        ncols = min(4, len(keys))
        nrows = math.ceil(len(keys) / ncols)
        fig = Figure(figsize=(4.2 * ncols, 3.2 * nrows))
        axes = fig.subplots(nrows, ncols, squeeze=False)
        for ax in axes.flat[len(keys) :]:
            ax.set_visible(False)
        for ax, key in zip(axes.flat, keys):
            x, ticks = _axis_values([row.get(key, row["index"]) for row in self.rows])
            for j, colour in zip(JOINTS, ("tab:green", "tab:orange", "tab:purple")):
                ax.plot(x, self.column(f"change_{j}_deg"), "o", ms=3, color=colour, label=j)
            if ticks is not None:
                ax.set_xticks(range(len(ticks)), ticks)
            ax.set_xlabel(key)
            ax.set_ylabel("net change [deg]")
            ax.grid(alpha=0.3)
        axes.flat[0].legend(fontsize=8)
        fig.suptitle(f"exufinger sweep: {self.scenario} ({len(self.rows)} runs)", fontsize=10)
        # fixed margins [in] for the axis labels and the title (tight_layout would cost a third of the plot)
        width, height = 4.2 * ncols, 3.2 * nrows
        fig.subplots_adjust(
            left=0.75 / width,
            right=1 - 0.15 / width,
            bottom=0.6 / height,
            top=1 - 0.45 / height,
            wspace=0.3,  # (fractions of an axis' width and height)
            hspace=0.4,
        )
        return save_figure(fig, path, dpi=120)

    def write(self, out: str | Path) -> list[Path]:
        """Replace the folder ``out`` as a whole with sweep.csv, sweep.json and sweep.png (see
        :class:`exufinger.simulation.files.ResultFolder`); returns the paths of the three files."""
        with ResultFolder(out, OUTPUT_PATTERNS, "sweep") as folder:
            self.write_files(folder)
        return [Path(out) / name for name in OUTPUT_PATTERNS]

    def write_files(self, folder: str | Path) -> list[Path]:
        """Write sweep.csv, sweep.json and sweep.png into ``folder`` (each file atomically)."""
        folder = Path(folder)
        return [self.to_csv(folder / "sweep.csv"), self.to_json(folder / "sweep.json"), self.plot(folder / "sweep.png")]


def _json_value(v: Any) -> Any:
    if isinstance(v, (float, np.floating)):
        return None if not math.isfinite(v) else float(v)
    if isinstance(v, np.integer):
        return int(v)
    return v


def _csv_cell(v: Any) -> str:
    if isinstance(v, str):
        v = " ".join(v.split())
        return '"' + v.replace('"', "'") + '"' if ("," in v or '"' in v) else v
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (float, np.floating)):
        return f"{v:.9g}"
    return str(v)


def _axis_values(values: list[Any]) -> tuple[list[float], list[str] | None]:
    """Numbers as they are; anything else (strings, booleans) as category positions and tick labels."""
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        return [float(v) for v in values], None
    labels = list(dict.fromkeys(str(v) for v in values))
    return [float(labels.index(str(v))) for v in values], labels


def sweep(
    design: Sequence[Mapping[str, Any]],
    scenario: str = "fig6-passive",
    params: Params | None = None,
    overrides: Mapping[str, Any] | None = None,
    workers: int = 1,
    mpi: bool = False,
    progress: bool = False,
) -> SweepResult:
    """Simulate ``scenario`` at every point of ``design`` (dicts of dotted keys; applied on top of
    ``params`` (the scenario's packaged preset if None) and ``overrides``). ``workers`` > 1: a multiprocessing pool of
    that size; ``mpi``: the MPI pool of ``mpiexec`` (see the module docstring). ``progress``: a progress
    bar on stderr. Raises :class:`ParameterError` (listing the point) before running if a point is invalid."""
    from exudyn.processing import ParameterVariation

    design = [dict(p) for p in design]
    if not design:
        raise ParameterError(["sweep: the design has no points"])
    if workers < 1:
        raise ParameterError([f"sweep: workers must be at least 1, got {workers}"])
    base = params if params is not None else default_params(scenarios.get(scenario).preset)
    overrides = dict(overrides or {})
    checked = _check_design(design, scenario, base, overrides)
    keys = list(dict.fromkeys(k for p in design for k in p))
    data: dict[str, Any] = {"scenario": scenario, "base": base, "overrides": overrides, "design": design}
    workers = min(workers, len(design))  # no more processes than runs
    backend = "mpi" if mpi else ("multiprocessing" if workers > 1 else "serial")
    if backend == "serial":  # (a pool would pickle every point's parameters into every task: workers resolve them)
        data["checked"] = checked
    t0 = time.perf_counter()
    # ParameterVariation prints its serial progress to stdout: to stderr, so that stdout stays the caller's
    with contextlib.redirect_stdout(sys.stderr):
        _, rows = ParameterVariation(
            run_point,
            {"point": list(range(len(design)))},
            parameterFunctionData=data,
            useMultiProcessing=backend != "serial",
            numberOfThreads=workers,
            useMPI=mpi,
            showProgress=progress,
        )
    wall = time.perf_counter() - t0
    if mpi:
        from mpi4py import MPI

        workers = max(1, MPI.COMM_WORLD.Get_size() - 1)
    return SweepResult(
        scenario=scenario,
        keys=keys,
        rows=list(rows),
        workers=workers,
        backend=backend,
        wall_time=wall,
        tendons=base.tendons,
    )


def _check_design(design: list[dict[str, Any]], scenario: str, base: Params, overrides: dict[str, Any]) -> list[Params]:
    """The resolved parameters of every point; raises ParameterError naming the first point the model would
    refuse, before any run (a worker reports only simulation faults)."""
    from exufinger.simulation.runner import scenario_params, start_problems

    out = []
    for i, point in enumerate(design):
        try:
            point_params = scenario_params(scenario, base, {**overrides, **point})
            problems = start_problems(point_params)
        except ParameterError as exc:
            problems = exc.problems
        if problems:
            raise ParameterError([f"sweep point {i} {point}: {p}" for p in problems])
        out.append(point_params)
    return out


# ----------------------------------------------------------------------------------------------
# designs from text (``--grid``, ``--random``)


def parse_grid(item: str) -> tuple[str, list[Any]]:
    """``KEY=LO:HI:N`` (N evenly spaced numbers) or ``KEY=V1,V2,...`` (TOML values) -> (key, values)."""
    key, sep, text = item.partition("=")
    if not sep or not key.strip() or not text.strip():
        raise ParameterError([f"--grid {item!r}: expected KEY=LO:HI:N or KEY=V1,V2,..."])
    parts = text.split(":")
    if len(parts) not in (1, 3):
        raise ParameterError(
            [
                f"--grid {item!r}: expected KEY=LO:HI:N (N values from LO to HI, e.g. "
                f"{key.strip()}=0.03:0.04:5) or KEY=V1,V2,...; got {len(parts)} ':'-separated parts"
            ]
        )
    if len(parts) == 3:
        lo_text, hi_text, n_text = (p.strip() for p in parts)
        lo, hi, n = _finite_number(parse_value(lo_text)), _finite_number(parse_value(hi_text)), parse_value(n_text)
        if lo is None or hi is None or not isinstance(n, int) or isinstance(n, bool):
            raise ParameterError([f"--grid {item!r}: LO and HI must be finite numbers and N a whole number"])
        if not 1 <= n <= MAX_POINTS:
            raise ParameterError([f"--grid {item!r}: N = {n} must be from 1 to {MAX_POINTS}"])
        if not math.isfinite(hi - lo):
            raise ParameterError([f"--grid {item!r}: the range is wider than a float can hold"])
        return key.strip(), linspace_values(lo, hi, n)
    return key.strip(), [parse_value(v.strip()) for v in text.split(",")]


def parse_range(item: str) -> tuple[str, tuple[float, float]]:
    """``KEY=LO:HI`` -> (key, (lo, hi))."""
    key, sep, text = item.partition("=")
    parts = text.split(":")
    values = [_finite_number(parse_value(p.strip())) for p in parts]
    if not sep or not key.strip() or len(values) != 2 or None in values or values[0] > values[1]:  # type: ignore[operator]
        raise ParameterError([f"--random {item!r}: expected KEY=LO:HI with finite numbers LO <= HI"])
    lo, hi = values
    if not math.isfinite(hi - lo):  # type: ignore[operator]
        raise ParameterError([f"--random {item!r}: the range is wider than a float can hold"])
    return key.strip(), (float(lo), float(hi))  # type: ignore[arg-type]


def _finite_number(v: Any) -> float | None:
    """``v`` as a finite float, or None if it is no number or beyond the float range."""
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        return None
    try:
        f = float(v)
    except OverflowError:
        return None
    return f if math.isfinite(f) else None
