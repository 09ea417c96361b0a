"""exufinger benchmarks: one command, one JSON file.

    python benchmarks/run.py --out benchmarks/results.json

measures, in one run (see docs/PERFORMANCE.md for the method and the recorded figures):

- ``step_cost``: cost per integration step [us] of the full model on the Fig. 6 scenario with Python and
  with symbolic user functions, against the same chain with Exudyn's built-in linear springs and no
  Python user function (the engine's floor), as ratios (bench_steps.py);
- ``simulate``: wall time of one whole ``exufinger.simulate("fig6-passive")`` per user-function kind and
  with the FMU's numerics;
- ``reproduce``: wall time of ``exufinger reproduce`` on the defaults (as shipped, and with
  ``--set simulation.user_functions=symbolic``);
- ``fmu``: the FMU's cost per doStep at a 1 ms communication step as a real-time factor, against an empty
  FMU, with the accuracy of the FMU accuracy check (bench_fmu.py);
- ``sweep``: sweep throughput (simulations per second) on 1 and 2 workers (multiprocessing) and, where
  mpiexec exists, on 2 MPI workers;
- ``breakdown``: where the time of one FMU communication step goes, in process: Exudyn's SolveSteps, the
  fault checks, the rest of the Python step, the outputs (bench_breakdown.py);
- ``scaling``: how the cost grows with simulated time, with the size of a sweep and with its workers
  (bench_scaling.py);
- ``peer``: the same model in MuJoCo (bench_mujoco.py, the ``bench`` extra), its deviation from exufinger
  and the cost ratio of exufinger's fast path to MuJoCo's (skipped without mujoco).

``targets`` compares the figures with the performance targets. Timings on a shared machine are
noisy: every figure is the fastest of ``--repeat`` runs. ``--quick`` is a smoke test (seconds, no targets).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_breakdown  # noqa: E402  (benchmarks/ is a folder of scripts, not a package)
import bench_fmu  # noqa: E402
import bench_mujoco  # noqa: E402
import bench_scaling  # noqa: E402
import bench_steps  # noqa: E402

import exufinger as ef  # noqa: E402
from exufinger.simulation.files import write_atomic  # noqa: E402

SECTIONS = ("step_cost", "simulate", "reproduce", "fmu", "sweep", "breakdown", "peer", "scaling")
TARGETS = {
    "step_cost_ratio_symbolic_to_floor": ("<=", 1.3),
    "fmu_real_time_factor": (">=", 25.0),
    "fmu_real_time_factor_with_io": (">=", 20.0),
    "reproduce_wall_s": ("<=", 3.0),
    "sweep_speedup_2_workers": (">=", 1.7),
    "peer_ratio_fast_to_mujoco": ("<=", 1.0),
    "sweep_16_outside_share": ("<", 0.1),
}
"""Performance targets (issue #17 where it sets one): the measured key, the comparison and the bound."""


def reproduce_wall(repeat: int) -> dict[str, Any]:
    """Wall time of the ``exufinger reproduce`` command (a fresh process, as a user runs it)."""
    if importlib.util.find_spec("exufinger.studies.reproduce") is None:
        return {"skipped": "exufinger.studies.reproduce is not available"}
    out: dict[str, Any] = {}
    for label, extra in (("defaults", []), ("reference", ["--numerics", "reference"])):
        walls, error = [], None
        for _ in range(repeat):
            with tempfile.TemporaryDirectory(prefix="exufinger-bench-reproduce-") as tmp:
                cmd = [sys.executable, "-m", "exufinger.cli.app", "reproduce", "--out", tmp, *extra]
                t0 = time.perf_counter()
                proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
                walls.append(time.perf_counter() - t0)
                if proc.returncode != 0:
                    error = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        out[label] = {
            "command": "exufinger reproduce --out DIR " + " ".join(extra),
            "wall_s": min(walls),
            "wall_s_all": [round(w, 3) for w in walls],
            "error": error,
        }
    return out


def sweep_throughput(points: int, repeat: int) -> dict[str, Any]:
    """Simulations per second of one sweep of ``points`` Fig. 6 runs (FDS speed from 3.3 to 3.5 cm/s) on
    1 worker (in process), 2 workers (multiprocessing pool) and, if mpiexec exists, 2 MPI workers; the fastest
    of ``repeat`` sweeps each, the 1- and 2-worker sweeps taking turns."""
    from exufinger.studies.sweep import grid_design, linspace_values, sweep

    design = grid_design({"tendon.FDS.speed": linspace_values(0.033, 0.035, points)})
    out: dict[str, Any] = {"scenario": "fig6-passive", "points": points, "repeat": repeat}
    runs: dict[int, list[Any]] = {1: [], 2: []}
    for _ in range(repeat):  # interleaved, so that a slow phase of the machine hits both alike
        for workers, timed in runs.items():
            timed.append(sweep(design, "fig6-passive", workers=workers))
    for workers, timed in runs.items():
        best = min(timed, key=lambda r: r.wall_time)
        out[f"workers_{workers}"] = {
            "backend": best.backend,
            "wall_s": best.wall_time,
            "simulations_per_s": best.throughput,
            "wall_s_all": [round(r.wall_time, 3) for r in timed],
            "failed": len(best.failed()),
        }
    out["speedup_2_workers"] = out["workers_2"]["simulations_per_s"] / out["workers_1"]["simulations_per_s"]
    out["mpi_2_workers"] = _mpi_sweep(points, repeat)
    return out


def _mpi_sweep(points: int, repeat: int) -> dict[str, Any]:
    mpiexec = shutil.which("mpiexec")
    if mpiexec is None:
        return {"skipped": "mpiexec not found (Debian: apt-get install openmpi-bin libopenmpi-dev)"}
    walls, last = [], None
    for _ in range(repeat):
        with tempfile.TemporaryDirectory(prefix="exufinger-bench-mpi-") as tmp:
            cmd = [
                mpiexec,
                "--allow-run-as-root",
                "--oversubscribe",
                "-n",
                "3",
                sys.executable,
                "-m",
                "mpi4py.futures",
                "-m",
                "exufinger.cli.app",
                "sweep",
                "fig6-passive",
                "--mpi",
                "--out",
                tmp,
                "--grid",
                f"tendon.FDS.speed=0.033:0.035:{points}",
                "--json",
            ]
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=1800)
            if proc.returncode != 0:
                return {"error": (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]}
            last = json.loads(proc.stdout)
            walls.append(last["wall_time_s"])
    return {
        "command": "mpiexec -n 3 python -m mpi4py.futures -m exufinger.cli.app sweep ... --mpi",
        "workers": last["workers"],
        "wall_s": min(walls),
        "simulations_per_s": points / min(walls),
        "wall_s_all": walls,
    }


def _load_average() -> list[float] | None:
    try:
        return [round(v, 2) for v in os.getloadavg()]
    except OSError:
        return None


def _python_loop_ms() -> float:
    """Machine speed: the fastest of 7 runs of ``sum(range(10**6))`` [ms]. Records made on different machines
    (or in different phases of a shared one) compare through it."""
    import timeit

    return round(1e3 * min(timeit.repeat("sum(range(10**6))", number=1, repeat=7)), 2)


def check_targets(results: dict[str, Any]) -> dict[str, Any]:
    """Each performance target: the measured figure and whether it is met (None: not measured)."""
    measured: dict[str, float | None] = {k: None for k in TARGETS}
    if "ratio_symbolic_to_floor" in results.get("step_cost", {}):
        measured["step_cost_ratio_symbolic_to_floor"] = results["step_cost"]["ratio_symbolic_to_floor"]
    # the FMU as built by default, doStep loop; it counts only on the FMU accuracy target (0.2 deg)
    finger = results.get("fmu", {}).get("finger", {})
    accuracy = finger.get("accuracy", {}).get("max_deviation_deg")
    if accuracy is not None and accuracy < finger["accuracy"]["target_deg"]:
        measured["fmu_real_time_factor"] = finger.get("do_step", {}).get("real_time_factor")
        measured["fmu_real_time_factor_with_io"] = finger.get("with_io", {}).get("real_time_factor")
    walls = [
        v["wall_s"]
        for v in results.get("reproduce", {}).values()
        if isinstance(v, dict) and "wall_s" in v and not v.get("error")
    ]
    if walls:
        measured["reproduce_wall_s"] = min(walls)
    if "speedup_2_workers" in results.get("sweep", {}):
        measured["sweep_speedup_2_workers"] = results["sweep"]["speedup_2_workers"]
    scaling = results.get("scaling", {}).get("sweep_size", {})
    if scaling.get("outside_points") == 16:
        measured["sweep_16_outside_share"] = scaling["outside_share_serial"]
    peer = results.get("peer", {}).get("step_0.1ms", {})
    if "ratio_fast_to_mujoco" in peer:
        measured["peer_ratio_fast_to_mujoco"] = peer["ratio_fast_to_mujoco"]
    out = {}
    for key, (op, target) in TARGETS.items():
        value = measured[key]
        met = None if value is None else {"<=": value <= target, ">=": value >= target, "<": value < target}[op]
        out[key] = {"target": f"{op} {target:g}", "measured": None if value is None else round(value, 4), "met": met}
    return out


def run(sections: list[str], repeat: int, quick: bool) -> dict[str, Any]:
    import exudyn

    results: dict[str, Any] = {
        "schema": "exufinger-benchmarks/1",
        "command": "python benchmarks/run.py " + " ".join(sys.argv[1:]),
        "machine": {
            "cpus": os.cpu_count(),
            "platform": platform.platform(),
            "python": platform.python_version(),
            "exudyn": exudyn.__version__,
            "exufinger": ef.__version__,
            "load_average_start": _load_average(),
            "python_loop_ms_start": _python_loop_ms(),
        },
        "quick": quick,
    }
    t_all = time.perf_counter()
    for name in sections:
        t0 = time.perf_counter()
        print(f"benchmark {name} ...", file=sys.stderr, flush=True)
        if name == "step_cost":
            # a run takes under a second: many repeats make the fastest one a quiet one
            results[name] = bench_steps.step_cost(repeat if quick else 5 * repeat, t_span=0.05 if quick else None)
        elif name == "simulate":
            results[name] = bench_steps.simulate_wall(repeat)
        elif name == "reproduce":
            results[name] = reproduce_wall(repeat)
        elif name == "fmu":
            results[name] = bench_fmu.fmu_cost(stop=0.02 if quick else 0.5, repeat=repeat, accuracy=not quick)
        elif name == "sweep":
            results[name] = sweep_throughput(2 if quick else 8, repeat)
        elif name == "breakdown":
            results[name] = bench_breakdown.step_breakdown(stop=0.02 if quick else 0.5, repeat=repeat)
        elif name == "peer":
            results[name] = bench_mujoco.peer_section(repeat, quick)
        elif name == "scaling":
            results[name] = bench_scaling.scaling(repeat, quick)
        results[name]["section_wall_s"] = round(time.perf_counter() - t0, 2)
    results["machine"]["load_average_end"] = _load_average()
    results["machine"]["python_loop_ms_end"] = _python_loop_ms()
    results["total_wall_s"] = round(time.perf_counter() - t_all, 2)
    if not quick:
        results["targets"] = check_targets(results)
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--out", default=str(HERE / "results.json"), help="JSON file to write (default: benchmarks/results.json)"
    )
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure, the fastest is kept (default 3)")
    parser.add_argument(
        "--only", default=",".join(SECTIONS), help=f"comma-separated sections of: {', '.join(SECTIONS)}"
    )
    parser.add_argument("--quick", action="store_true", help="tiny problem sizes, one repeat: a smoke test")
    args = parser.parse_args(argv)
    sections = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        parser.error(f"unknown section(s) {', '.join(unknown)}; known: {', '.join(SECTIONS)}")
    results = run(sections, 1 if args.quick else args.repeat, args.quick)
    write_atomic(args.out, json.dumps(results, indent=1) + "\n")
    for key, t in results.get("targets", {}).items():
        state = "not measured" if t["met"] is None else ("met" if t["met"] else "MISSED")
        print(f"{key:38s} target {t['target']:>8s}  measured {t['measured']}  {state}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
