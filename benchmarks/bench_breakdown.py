"""Where the time of one FMU communication step goes, measured in process.

:func:`step_breakdown` runs the co-simulation class the FMU wraps (``exufinger.cosim.engine.FingerCoSim``,
length drive, the FMU's numerics of ``exufinger.cosim.variables.FMU_NUMERICS``) for ``stop/step``
communication steps of 1 ms from t = 0, as the FMU does, and times each part of every ``do_step``:

- ``solve_steps``: Exudyn's ``SolveSteps`` call (the implicit steps, with the Python pre-step function);
- ``checks``: the per-step fault checks (``Sampler.check``: plausibility and routing range);
- ``python_other``: the rest of ``do_step`` (drive reconstruction, step-size control, solver settings);
- ``outputs``: computing every FMU output once after the step (a master that reads outputs pays it).

The parts are timed in the same loop with ``time.perf_counter`` (about 0.1 us per call), mean over the
steps, fastest of ``repeat`` loops by total. The costs of pythonfmu and fmpy per call come from the
``fmu`` section of run.py (the empty FMU and the ``with_io`` loop), not from here.
"""

from __future__ import annotations

import time
from typing import Any

PARTS = ("solve_steps", "checks", "python_other", "outputs")


class _TimedSolver:
    """The stepper's solver with its ``SolveSteps`` calls timed (every other attribute passes through)."""

    def __init__(self, solver: Any):
        self._solver = solver
        self.seconds = 0.0

    def SolveSteps(self, mbs: Any, settings: Any) -> Any:  # noqa: N802  (Exudyn's name)
        t0 = time.perf_counter()
        try:
            return self._solver.SolveSteps(mbs, settings)
        finally:
            self.seconds += time.perf_counter() - t0

    def __getattr__(self, name: str) -> Any:
        return getattr(self._solver, name)


def _one_loop(step: float, stop: float) -> dict[str, Any]:
    from exufinger.cosim.engine import FingerCoSim
    from exufinger.cosim.variables import fmu_default_params

    cosim = FingerCoSim(fmu_default_params(), "length")
    stepper = cosim.stepper
    solver = _TimedSolver(stepper.solver)
    stepper.solver = solver
    sampler = cosim._sampler  # noqa: SLF001  (a benchmark of the engine's internals)
    check = sampler.check
    check_s = [0.0]

    def timed_check(t: float) -> Any:
        t0 = time.perf_counter()
        try:
            return check(t)
        finally:
            check_s[0] += time.perf_counter() - t0

    sampler.check = timed_check  # type: ignore[method-assign]
    n = round(stop / step)
    total = outputs = 0.0
    newton0 = stepper._it.newtonStepsCount  # noqa: SLF001
    for k in range(n):
        t0 = time.perf_counter()
        cosim.do_step(k * step, step)
        t1 = time.perf_counter()
        cosim.outputs  # noqa: B018  (computed on first read)
        outputs += time.perf_counter() - t1
        total += t1 - t0
    us = 1e6 / n
    return {
        "steps": n,
        "do_step_us": total * us,
        "solve_steps_us": solver.seconds * us,
        "checks_us": check_s[0] * us,
        "python_other_us": (total - solver.seconds - check_s[0]) * us,
        "outputs_us": outputs * us,
        "integration_steps_per_do_step": stepper.steps / n,
        "newton_iterations_per_do_step": (stepper._it.newtonStepsCount - newton0) / n,  # noqa: SLF001
    }


def step_breakdown(step: float = 1e-3, stop: float = 0.5, repeat: int = 3) -> dict[str, Any]:
    """The per-part costs [us per communication step] of ``FingerCoSim.do_step`` and of computing the
    outputs (see the module docstring), fastest of ``repeat`` loops of ``stop/step`` steps."""
    runs = [_one_loop(step, stop) for _ in range(repeat)]
    best = min(runs, key=lambda r: r["do_step_us"] + r["outputs_us"])
    return {"communication_step_s": step, "simulated_s": stop, "repeat": repeat, **best}
