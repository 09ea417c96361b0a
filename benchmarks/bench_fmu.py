"""FMU cost per doStep at a 1 ms communication step, as a real-time factor, against an empty FMU.

:func:`fmu_cost` builds the finger FMU (FMI 2.0, ``exufinger.fmu_tools.build_fmu``) with the package
defaults and with symbolic user functions, and the empty FMU of ``empty_slave.py``, then times each in
its own process (a pythonfmu slave's module loads once per process) by running this file as a script:
fmpy instantiates the FMU, initializes it, and only the loop of ``doStep`` calls is timed.

Real-time factor = simulated time / wall time of the doStep loop (10 = ten times faster than real time).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent


def time_do_steps(fmu_path: str, step: float, stop: float) -> dict[str, Any]:
    """Instantiate ``fmu_path`` with fmpy, initialize, and time ``stop/step`` doStep calls."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu_path)
    unzipped = extract(fmu_path)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier,
                    instanceName="benchmark")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    n = int(round(stop / step))
    t = 0.0
    t0 = time.perf_counter()
    for k in range(n):
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
        t = (k + 1) * step
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return {"do_steps": n, "wall_s": wall, "us_per_do_step": 1e6 * wall / n, "real_time_factor": n * step / wall}


def _time_in_subprocess(fmu_path: Path, step: float, stop: float) -> dict[str, Any]:
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), str(fmu_path), "--step", str(step),
                           "--stop", str(stop)], capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


FINGER_VARIANTS = {
    "finger_python": {"simulation.user_functions": "python"},
    "finger_symbolic": {"simulation.user_functions": "symbolic"},
    "finger_symbolic_step_1ms": {"simulation.user_functions": "symbolic", "simulation.step": 1e-3},
}
"""Finger FMUs timed: the defaults, symbolic user functions, and symbolic with one integration step per
1 ms communication step (see bench_steps.step_accuracy for what that costs in accuracy)."""


def fmu_cost(step: float = 1e-3, stop: float = 0.5, repeat: int = 3) -> dict[str, Any]:
    """Per FMU (the :data:`FINGER_VARIANTS` and the empty one): the fastest of ``repeat`` timed runs of
    ``stop/step`` doSteps. Skipped with a message if exufinger has no FMU support yet."""
    try:
        from exufinger.fmu_tools import build_fmu, build_script_fmu
    except ImportError as exc:
        return {"skipped": f"exufinger.fmu_tools is not available ({exc}); the FMU benchmark needs the FMU issue"}
    import exufinger as ef

    out: dict[str, Any] = {"communication_step_s": step, "simulated_s": stop, "repeat": repeat}
    with tempfile.TemporaryDirectory(prefix="exufinger-bench-fmu-") as tmp:
        tmp = Path(tmp)
        fmus = {"empty": build_script_fmu(HERE / "empty_slave.py", tmp / "empty.fmu", fmi=2)}
        for name, overrides in FINGER_VARIANTS.items():
            params = ef.with_overrides(ef.default_params(), {**overrides, "simulation.output_interval": step})
            fmus[name] = build_fmu(tmp / f"{name}.fmu", fmi=2, params=params)
        for name, path in fmus.items():
            runs = [_time_in_subprocess(path, step, stop) for _ in range(repeat)]
            ok = [r for r in runs if "error" not in r]
            out[name] = min(ok, key=lambda r: r["wall_s"]) if ok else runs[0]
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description="time the doStep loop of one FMU (prints one JSON line)")
    parser.add_argument("fmu")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    parser.add_argument("--stop", type=float, default=0.5, help="simulated time [s]")
    args = parser.parse_args()
    print(json.dumps(time_do_steps(args.fmu, args.step, args.stop)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
