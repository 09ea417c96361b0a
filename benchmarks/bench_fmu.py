"""FMU cost per doStep at a 1 ms communication step, as a real-time factor, against an empty FMU.

:func:`fmu_cost` builds the finger FMU (FMI 2.0, ``exufinger.cosim.tools.build_fmu``) in the variants of
:data:`FINGER_VARIANTS` and the empty FMU of ``empty_slave.py``, and times each in its own process (a
pythonfmu slave's module loads once per process) by running this file as a script: fmpy instantiates
the FMU and initializes it, and only the loop over the communication steps is timed, in two forms:

- ``do_step``: doStep calls only (the headline figure; the finger computes its outputs when
  they are first read, so this is the integration and the per-step fault checks);
- ``with_io``: per step, set the two length inputs, doStep, read every Real output (what a controller
  that logs everything costs).

Real-time factor = simulated time / wall time of the loop (10 = ten times faster than real time). Each
finger variant also reports its accuracy as in the FMU accuracy check: the Fig. 6 shortening ramp
fed as an input at the communication step, largest joint-angle deviation from
``exufinger.simulate("fig6-passive")`` (the library's fixed 0.1 ms steps).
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

FINGER_VARIANTS: dict[str, dict[str, Any] | None] = {
    "finger": None,
    "finger_bodies": {"simulation.chain": "bodies"},
    "finger_reeving": {"simulation.rope_model": "reeving"},
    "finger_reference_numerics": {
        "simulation.user_functions": "python",
        "simulation.step_control": "fixed",
        "simulation.newton_tolerance": 1e-8,
        "simulation.rope_model": "reeving",
    },
    "finger_symbolic_fixed": {
        "simulation.step_control": "fixed",
        "simulation.newton_tolerance": 1e-8,
        "simulation.rope_model": "reeving",
    },
    "finger_excitation": {"drive.mode": "excitation"},
}
"""Finger FMUs timed, as overrides of exufinger.cosim.variables.fmu_default_params: ``finger`` is the FMU as
``exufinger fmu build`` makes it (symbolic user functions, adaptive steps, Newton tolerance 1e-5,
moment-arm ropes, the kinematic tree); ``finger_bodies`` the same with a rigid body per phalanx (the FMU
default before the tree); ``finger_reeving`` the same with Exudyn's reeving systems, and so with the bodies
(the FMU default before the moment-arm ropes); ``finger_reference_numerics`` has the reference numerics
(Python user functions, fixed 0.1 ms steps, Newton tolerance 1e-8, reeving systems);
``finger_symbolic_fixed`` only the symbolic user functions; ``finger_excitation`` is the FMU as built,
driven by its muscles (drive = 'excitation', both excitations :data:`EXCITATION`: the muscles pull the finger
to its joint ends within the 0.5 s)."""
EXCITATION = 0.03
"""Excitation of both muscles in the ``finger_excitation`` runs."""

INPUTS = ("shortening_FDS", "shortening_FDP")


def time_loop(fmu_path: str, step: float, stop: float, io: bool, excitation: float | None = None) -> dict[str, Any]:
    """Instantiate ``fmu_path`` with fmpy, initialize, and time ``stop/step`` communication steps (with
    ``io``: set the inputs of :data:`INPUTS` (or of the empty FMU) and read every Real output each step).
    ``excitation``: also set the excitation inputs to it (before the loop, and each step with ``io``)."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu_path)
    unzipped = extract(fmu_path)
    fmu = FMU2Slave(
        guid=md.guid, unzipDirectory=unzipped, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="benchmark"
    )
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    driving = {
        **{n: 0.0 for n in INPUTS},
        **({f"excitation_{t}": excitation for t in ("FDS", "FDP")} if excitation else {}),
    }
    chosen = [v for v in md.modelVariables if v.causality == "input" and (v.name in driving or v.name.startswith("u"))]
    inputs = [v.valueReference for v in chosen]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    values = [driving.get(v.name, 0.0) for v in chosen]
    fmu.setReal(inputs, values)
    n = int(round(stop / step))
    t = 0.0
    t0 = time.perf_counter()
    for k in range(n):
        if io:
            fmu.setReal(inputs, values)  # 0: the FMU's internal ramp (tendon.*.speed) drives
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=step)
        if io:
            fmu.getReal(outputs)
        t = (k + 1) * step
    wall = time.perf_counter() - t0
    fmu.terminate()
    fmu.freeInstance()
    return {
        "steps": n,
        "wall_s": wall,
        "us_per_step": 1e6 * wall / n,
        "real_time_factor": n * step / wall,
        "inputs_set": len(inputs) if io else 0,
        "outputs_read": len(outputs) if io else 0,
    }


def ramp_accuracy(fmu_path: Path, step: float) -> dict[str, Any]:
    """The FMU accuracy check: the Fig. 6 ramp as an input sampled every ``step`` [s], largest
    joint-angle deviation [deg] from the library's Fig. 6 run, and where it occurs."""
    import numpy as np
    from fmpy import simulate_fmu

    import exufinger as ef

    lib = ef.simulate("fig6-passive")
    t = np.arange(round(lib.t_stop / step) + 2) * step
    from fmpy import read_model_description

    # every input (all but the shortening ones stay 0 in length drive)
    names = [v.name for v in read_model_description(str(fmu_path)).modelVariables if v.causality == "input"]
    sig = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    sig["time"] = t
    for tn in lib.tendons:
        sig[f"shortening_{tn}"] = lib.params.tendon.get(tn).speed * t
    r = simulate_fmu(
        str(fmu_path),
        stop_time=lib.t_stop,
        output_interval=step,
        input=sig,
        start_values={"tendon.FDS.speed": 0.0, "tendon.FDP.speed": 0.0, "stop_at_angle": False},
    )
    fmu_deg = np.degrees(np.column_stack([r[f"theta_{j}"] for j in ef.JOINTS]))
    lib_deg = np.column_stack([lib[f"theta_{j}_deg"] for j in ef.JOINTS])
    dev = np.abs(fmu_deg - lib_deg).max(axis=1)
    k = int(dev.argmax())
    late = lib.time >= 0.1
    return {
        "max_deviation_deg": float(dev.max()),
        "at_s": float(lib.time[k]),
        "max_deviation_from_0.1_s_deg": float(dev[late].max()),
        "target_deg": 0.2,
    }


def _time_in_subprocess(fmu_path: Path, step: float, stop: float, io: bool, excitation: float | None) -> dict[str, Any]:
    cmd = [sys.executable, str(Path(__file__).resolve()), str(fmu_path), "--step", str(step), "--stop", str(stop)]
    cmd += ["--excitation", str(excitation)] if excitation else []
    proc = subprocess.run(cmd + (["--io"] if io else []), capture_output=True, text=True, timeout=1800)
    if proc.returncode != 0:
        return {"error": (proc.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(proc.stdout.strip().splitlines()[-1])


def fmu_cost(step: float = 1e-3, stop: float = 0.5, repeat: int = 3, accuracy: bool = True) -> dict[str, Any]:
    """Per FMU (the :data:`FINGER_VARIANTS` and the empty one) and loop form: the fastest of ``repeat``
    timed runs of ``stop/step`` communication steps, the FMUs and forms taking turns in each round; with
    ``accuracy`` also :func:`ramp_accuracy`."""
    import exufinger as ef
    from exufinger.cosim.tools import build_fmu, build_script_fmu
    from exufinger.cosim.variables import fmu_default_params

    out: dict[str, Any] = {"communication_step_s": step, "simulated_s": stop, "repeat": repeat}
    with tempfile.TemporaryDirectory(prefix="exufinger-bench-fmu-") as tmp:
        tmp = Path(tmp)
        fmus = {"empty": build_script_fmu(HERE / "empty_slave.py", tmp / "empty.fmu", fmi=2)}
        for name, overrides in FINGER_VARIANTS.items():
            params = ef.with_overrides(fmu_default_params(), {**(overrides or {}), "simulation.output_interval": step})
            fmus[name] = build_fmu(tmp / f"{name}.fmu", fmi=2, params=params)
            out[name] = {
                "params": {
                    k: getattr(params.simulation, k.split(".")[1])
                    for k in (
                        "simulation.user_functions",
                        "simulation.step_control",
                        "simulation.step",
                        "simulation.step_tolerance",
                        "simulation.newton_tolerance",
                        "simulation.rope_model",
                        "simulation.chain",
                    )
                }
            }
        out["empty"] = {}
        forms = (("do_step", False), ("with_io", True))
        runs: dict[tuple[str, str], list[dict[str, Any]]] = {(n, f): [] for n in fmus for f, _ in forms}
        for _ in range(repeat):  # interleaved, so that a slow phase of the machine hits every FMU alike
            for name, path in fmus.items():
                excitation = EXCITATION if name == "finger_excitation" else None
                for form, io in forms:
                    runs[name, form].append(_time_in_subprocess(path, step, stop, io, excitation))
        for (name, form), timed in runs.items():
            ok = [r for r in timed if "error" not in r]
            out[name][form] = min(ok, key=lambda r: r["wall_s"]) if ok else timed[0]
        if accuracy:
            for name, path in fmus.items():
                if name not in ("empty", "finger_excitation"):  # (the Fig. 6 ramp is a length drive)
                    out[name]["accuracy"] = ramp_accuracy(path, step)
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description="time the communication-step loop of one FMU (prints one JSON line)")
    parser.add_argument("fmu")
    parser.add_argument("--step", type=float, default=1e-3, help="communication step [s]")
    parser.add_argument("--stop", type=float, default=0.5, help="simulated time [s]")
    parser.add_argument("--io", action="store_true", help="set the inputs and read every Real output each step")
    parser.add_argument("--excitation", type=float, default=None, help="also set the excitation inputs (0..1)")
    args = parser.parse_args()
    print(json.dumps(time_loop(args.fmu, args.step, args.stop, args.io, args.excitation)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
