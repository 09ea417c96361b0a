"""Population study: the Fig. 6 scenario for a population of virtual index fingers.

Each virtual finger draws its three phalanx lengths from Table 1 of Kamper et al. (2002) (mean = the
packaged default, SD as the paper reports: proximal 0.3, middle 0.2, distal 0.1 cm) and its joint damping
B from Table 2 (SD: DIP 0.08, PIP 0.13, MCP 0.23 x 1e-2 N m s/rad), the only passive-torque coefficients
with a reported spread. Draws are normal, redrawn beyond 3 SD. Mass, inertia and centre of mass follow the
length as the paper built its segments (thickness scaled by the length ratio, section 2.1): a phalanx
k times as long is k^3 times as heavy, k^5 times the inertia, centre of mass k times as far out.

All fingers run through :func:`exufinger.studies.sweep.sweep` (exudyn ParameterVariation; ``workers`` processes)
on the packaged fast numerics by default (``numerics="reference"`` for the reference ones; docs/MODEL.md
"Numerics"). docs/POPULATION.md has the numbers of a 300-finger run.
"""

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import exufinger as ef
from exufinger.simulation.files import ResultFolder, save_figure
from exufinger.studies.sweep import OUTPUT_PATTERNS, SweepResult, sweep

LENGTH_SD = {"proximal": 0.003, "middle": 0.002, "distal": 0.001}
"""Table 1 of the paper: SD of the segment lengths [m] (six subjects)."""
DAMPING_SD = {"DIP": 0.0008, "PIP": 0.0013, "MCP": 0.0023}
"""Table 2 of the paper: SD of the damping B [N m s/rad]."""
TRUNCATE_SD = 3.0


@dataclass
class PopulationResult:
    """The sampled fingers (``design``: dotted-key overrides per finger), their runs (``table``), the
    nominal finger's run and the spread of the net joint changes (``stats``, deg)."""

    design: list[dict[str, float]]
    table: SweepResult
    nominal: ef.Result
    stats: dict[str, Any]


def _truncated_normal(rng: np.random.Generator, mean: float, sd: float, n: int) -> np.ndarray:
    z = rng.standard_normal(n)
    while np.any(np.abs(z) > TRUNCATE_SD):
        bad = np.abs(z) > TRUNCATE_SD
        z[bad] = rng.standard_normal(int(bad.sum()))
    return mean + sd * z


def sample_fingers(n: int, seed: int = 2002, params: ef.Params | None = None) -> list[dict[str, float]]:
    """``n`` virtual fingers as dotted-key overrides of ``params`` (packaged defaults if None)."""
    base = params if params is not None else ef.default_params()
    rng = np.random.default_rng(seed)
    columns: dict[str, np.ndarray] = {}
    for seg, sd in LENGTH_SD.items():
        s = base.segment.phalanx(seg)
        length = _truncated_normal(rng, s.length, sd, n)
        k = length / s.length
        columns[f"segment.{seg}.length"] = length
        columns[f"segment.{seg}.mass"] = s.mass * k**3
        columns[f"segment.{seg}.inertia"] = s.inertia * k**5
        columns[f"segment.{seg}.com"] = s.com * k
    for joint, sd in DAMPING_SD.items():
        columns[f"passive.{joint}.damping"] = _truncated_normal(rng, base.passive.joint(joint).damping, sd, n)
    return [{key: float(col[i]) for key, col in columns.items()} for i in range(n)]


def spread(table: SweepResult) -> dict[str, Any]:
    """Mean, SD, percentiles (5, 50, 95), min and max of each joint's net change [deg] and of the stop
    time [s] over the fingers that ran; the joint that triggered each stop; failures."""
    ok = [r for r in table.rows if not r["error"]]
    out: dict[str, Any] = {"n": len(table.rows), "failed": len(table.rows) - len(ok)}
    columns = {f"change_{j}_deg": j for j in ef.JOINTS} | {"t_stop": "t_stop"}
    for col, name in columns.items():
        v = np.array([r[col] for r in ok])
        p5, p50, p95 = np.percentile(v, [5, 50, 95])
        out[name] = {
            "mean": float(v.mean()),
            "sd": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "p5": float(p5),
            "median": float(p50),
            "p95": float(p95),
            "min": float(v.min()),
            "max": float(v.max()),
        }
    stops = [max(ef.JOINTS, key=lambda j: r[f"final_{j}_deg"]) for r in ok if r["stop_reason"] == "stop_angle"]
    out["stopped_by"] = {j: stops.count(j) for j in ef.JOINTS}
    keys = [k for k in table.keys if not k.endswith((".mass", ".inertia", ".com"))]
    out["correlation"] = (
        {
            k: {j: float(np.corrcoef([r[k] for r in ok], [r[f"change_{j}_deg"] for r in ok])[0, 1]) for j in ef.JOINTS}
            for k in keys
        }
        if len(ok) > 2
        else {}
    )
    return out


def run(
    n: int = 300,
    seed: int = 2002,
    workers: int = 1,
    numerics: str = "fast",
    out: str | Path | None = None,
    show: bool = False,
    progress: bool = False,
) -> PopulationResult:
    """Sample ``n`` fingers, run the Fig. 6 scenario for each on ``workers`` processes and return the
    spread. ``out``: also write the table (sweep.csv/.json/.png) and population.png there. ``show``:
    open the histogram window (matplotlib). ``progress``: a progress bar on stderr."""
    params = ef.with_numerics(ef.default_params(), numerics)
    design = sample_fingers(n, seed, params)
    table = sweep(design, "fig6-passive", params=params, workers=workers, progress=progress)
    nominal = ef.simulate("fig6-passive", params=params)
    result = PopulationResult(design=design, table=table, nominal=nominal, stats=spread(table))
    if out is not None or show:
        import matplotlib.pyplot as plt

        fig = plot(result)
        if out is not None:  # the folder is replaced as a whole (an interrupted run leaves the old one)
            with ResultFolder(out, (*OUTPUT_PATTERNS, "population.png"), "population") as folder:
                table.write_files(folder)
                save_figure(fig, folder / "population.png", dpi=120)
        if show:
            plt.show()
        plt.close(fig)
    return result


def plot(result: PopulationResult):
    """Histograms of the net change of each joint [deg], the nominal finger marked."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2), sharey=True)
    ok = [r for r in result.table.rows if not r["error"]]
    nominal = result.nominal.change_deg()
    for ax, j in zip(axes, ef.JOINTS):
        ax.hist([r[f"change_{j}_deg"] for r in ok], bins=20, color="0.6")
        ax.axvline(nominal[j], color="k", lw=1.5, label="nominal finger")
        ax.set_xlabel(f"net change {j} [deg]")
    axes[0].set_ylabel("fingers")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Fig. 6 scenario, {len(ok)} virtual fingers (Table 1 lengths, Table 2 damping)", fontsize=10)
    fig.tight_layout()
    return fig


if __name__ == "__main__":
    import argparse
    import json

    cli = argparse.ArgumentParser(
        description="Population study: the Fig. 6 run for N virtual fingers; prints the "
        "spread of the net joint changes [deg] and stop times [s] as JSON."
    )
    cli.add_argument("n", nargs="?", type=int, default=300, help="number of fingers (default 300)")
    cli.add_argument("workers", nargs="?", type=int, default=1, help="parallel processes (default 1)")
    cli.add_argument("out", nargs="?", default=None, help="also write the table and population.png into this folder")
    a = cli.parse_args()
    res = run(n=a.n, workers=a.workers, out=a.out, progress=True)
    print(json.dumps({"nominal_change_deg": res.nominal.change_deg(), **res.stats}, indent=1))
