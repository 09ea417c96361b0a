"""Cost per integration step of the full model on the Fig. 6 scenario, against the engine's floor.

The variants step the same interval [0, t_stop of Fig. 6] with :class:`exufinger.Stepper` in chunks of
``simulation.output_interval``, as :func:`exufinger.simulation.runner.run_model` does (recording excluded: it is
the same for all):

All variants have fixed steps of ``simulation.step`` and Newton tolerance 1e-8 (the reference numerics,
exufinger.params.NUMERICS), so that a step is the same step in each:

- ``python``: the reference numerics, eq. (1) and the drive as Python user functions (the readable reference);
- ``symbolic``: ``simulation.user_functions = "symbolic"`` (exufinger.model.symbolic);
- ``symbolic_moment_arm``: symbolic and ``simulation.rope_model = "moment_arm"`` (exufinger.model.ropes): the
  same model with the ropes' Exudyn element replaced; below the floor, which keeps the reeving systems;
- ``symbolic_moment_arm_tree``: the same on the kinematic tree (``simulation.chain = "tree"``), the FMU's
  choice;
- ``floor``: the same chain, ropes and drive with no Python user function at all: passive torques off,
  the drive's symbolic offset, and Exudyn's built-in linear torsional spring-dampers at each joint (K of
  Table 2 at the initial angle, B of Table 2, no torque in the initial posture).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from exudyn.itemInterface import ObjectConnectorTorsionalSpringDamper, VObjectConnectorTorsionalSpringDamper

import exufinger as ef
from exufinger.model.passive import horner
from exufinger.params import NUMERICS

REFERENCE = NUMERICS["reference"]
VARIANT_OVERRIDES: dict[str, dict[str, Any]] = {
    "python": dict(REFERENCE),
    "symbolic": {**REFERENCE, "simulation.user_functions": "symbolic"},
    "symbolic_moment_arm": {
        **REFERENCE,
        "simulation.user_functions": "symbolic",
        "simulation.rope_model": "moment_arm",
    },
    "symbolic_moment_arm_tree": {
        **REFERENCE,
        "simulation.user_functions": "symbolic",
        "simulation.rope_model": "moment_arm",
        "simulation.chain": "tree",
    },
    "floor": {**REFERENCE, "simulation.user_functions": "symbolic", "passive.enabled": False},  # + add_linear_springs
}
VARIANTS = tuple(VARIANT_OVERRIDES)


def variant_params(variant: str, base: ef.Params) -> ef.Params:
    return ef.with_overrides(base, VARIANT_OVERRIDES[variant])


def add_linear_springs(model: ef.FingerModel, passive_of: ef.Params) -> None:
    """The floor's built-in torsional spring-dampers (no user function), one per joint."""
    mbs = model.mbs
    theta0 = np.radians(model.params.initial.angles_deg())
    for i, j in enumerate(ef.JOINTS):
        jp = passive_of.passive.joint(j)
        markers = list(mbs.GetObject(model.joints[j])["markerNumbers"])
        # the connector's rotation is -theta (flexion is about -z): offset = -theta0 means no initial torque
        mbs.AddObject(
            ObjectConnectorTorsionalSpringDamper(
                markerNumbers=markers,
                stiffness=horner(jp.stiffness, theta0[i]),
                damping=jp.damping,
                offset=-theta0[i],
                visualization=VObjectConnectorTorsionalSpringDamper(show=False),
            )
        )
    mbs.Assemble()


def step_once(variant: str, base: ef.Params, t_span: float) -> dict[str, Any]:
    """Build ``variant`` and step it over [0, t_span]; wall time of the stepping only."""
    params = variant_params(variant, base)
    model = ef.build_model(params)
    if variant == "floor":
        add_linear_springs(model, base)
    stepper = ef.Stepper(model)
    dt_out = params.simulation.output_interval
    n_out = int(round(t_span / dt_out))
    t0 = time.perf_counter()
    for k in range(1, n_out + 1):
        stepper.advance(k * dt_out)
    wall = time.perf_counter() - t0
    it = stepper.solver.it
    n_steps = stepper.steps
    out = {
        "wall_s": wall,
        "steps": n_steps,
        "us_per_step": 1e6 * wall / n_steps,
        "newton_iterations_per_step": it.newtonStepsCount / n_steps,
        "jacobians": int(it.newtonJacobiCount),
        "final_deg": [round(math.degrees(v), 3) for v in model.joint_state()[0]],
    }
    stepper.finalize()
    return out


def step_cost(repeat: int = 5, t_span: float | None = None) -> dict[str, Any]:
    """The variants, each ``repeat`` times (interleaved, so that machine load hits all alike);
    per variant the run with the least wall time is reported."""
    base = ef.scenario_params("fig6-passive")
    if t_span is None:
        t_span = ef.simulate("fig6-passive").t_stop
    runs: dict[str, list[dict[str, Any]]] = {v: [] for v in VARIANTS}
    for _ in range(repeat):
        for v in VARIANTS:
            runs[v].append(step_once(v, base, t_span))
    best = {v: min(rs, key=lambda r: r["wall_s"]) for v, rs in runs.items()}
    for v in VARIANTS:
        best[v]["us_per_step_all"] = [round(r["us_per_step"], 2) for r in runs[v]]
    floor = best["floor"]["us_per_step"]
    median = {v: float(np.median([r["us_per_step"] for r in rs])) for v, rs in runs.items()}
    return {
        "scenario": "fig6-passive",
        "t_span_s": t_span,
        "repeat": repeat,
        "variants": best,
        "ratio_symbolic_to_floor": best["symbolic"]["us_per_step"] / floor,
        "ratio_python_to_floor": best["python"]["us_per_step"] / floor,
        "ratio_symbolic_moment_arm_to_floor": best["symbolic_moment_arm"]["us_per_step"] / floor,
        "ratio_symbolic_moment_arm_tree_to_floor": best["symbolic_moment_arm_tree"]["us_per_step"] / floor,
        "speedup_symbolic_over_python": best["python"]["us_per_step"] / best["symbolic"]["us_per_step"],
        # the ratio of the fastest runs is the figure; the ratio of medians shows how load distorted it
        "ratio_symbolic_to_floor_of_medians": median["symbolic"] / median["floor"],
    }


SIMULATE_VARIANTS = {
    "python": dict(REFERENCE),
    "symbolic": {**REFERENCE, "simulation.user_functions": "symbolic"},
    "defaults": {},
    "fmu_numerics": None,
}
"""Variants of :func:`simulate_wall`: the reference numerics, the same with symbolic user functions, the
packaged defaults (the fast numerics) and the FMU's numerics (exufinger.cosim.variables.FMU_NUMERICS:
symbolic, adaptive steps, Newton tolerance 1e-5, moment-arm ropes, the kinematic tree)."""


def simulate_wall(repeat: int = 3) -> dict[str, Any]:
    """Wall time of a whole ``exufinger.simulate("fig6-passive")`` (build, stepping, recording) per variant
    of :data:`SIMULATE_VARIANTS`, and each variant's largest joint-angle deviation [deg] from the first."""
    from exufinger.cosim.variables import FMU_NUMERICS

    out: dict[str, Any] = {}
    reference = None
    for name, overrides in SIMULATE_VARIANTS.items():
        overrides = overrides if overrides is not None else FMU_NUMERICS
        walls = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            r = ef.simulate("fig6-passive", overrides=overrides)
            walls.append(time.perf_counter() - t0)
        reference = r if reference is None else reference
        n = min(len(r.time), len(reference.time))
        dev = max(float(np.abs(r[f"theta_{j}_deg"][:n] - reference[f"theta_{j}_deg"][:n]).max()) for j in ef.JOINTS)
        out[name] = {
            "overrides": dict(overrides),
            "wall_s": min(walls),
            "wall_s_all": [round(w, 4) for w in walls],
            "max_deviation_from_python_deg": dev,
        }
    return out
