"""Run a scenario: parameters -> model -> stepping with the stop rule -> :class:`~exufinger.result.Result`."""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

import numpy as np

from .model import FingerModel, SimulationError, Stepper, build_model
from .params import JOINTS, TENDONS, Params, default_params, with_overrides
from .result import Result
from .routing import fingertip
from . import scenarios

SLACK_TENSION = 0.0
"""A rope whose force is at or below this [N] is reported slack."""


def scenario_params(name: str, params: Params | None = None, overrides: Mapping[str, Any] | None = None) -> Params:
    """The resolved parameters of scenario ``name``: base params (packaged defaults if None), then the
    scenario's own overrides, then ``overrides``."""
    scenario = scenarios.get(name)
    base = params if params is not None else default_params()
    resolved = with_overrides(base, scenario.overrides(base))
    return with_overrides(resolved, overrides)


def _kwargs_to_overrides(kw: Mapping[str, Any]) -> dict[str, Any]:
    return {k.replace("__", "."): v for k, v in kw.items()}


class Recorder:
    """Samples a model's signals into lists."""

    def __init__(self, model: FingerModel):
        self.model = model
        self.time: list[float] = []
        self.rows: dict[str, list[float]] = {}
        self._last_length = {t: model.initial_path_length[t] for t in TENDONS}
        radii = [el.radius for t in TENDONS for el in model.paths[t] if el.radius > 0]
        # a rope that jumps over a sheave changes its length by 2*pi*r at once
        self._jump = math.pi * min(radii) if radii else math.inf

    def sample(self, t: float) -> dict[str, float]:
        m = self.model
        theta, omega = m.joint_state()
        row: dict[str, float] = {}
        for i, j in enumerate(JOINTS):
            row[f"theta_{j}"] = theta[i]
            row[f"theta_{j}_deg"] = math.degrees(theta[i])
            row[f"omega_{j}"] = omega[i]
        for tn in TENDONS:
            length = m.rope_length(tn)
            if abs(length - self._last_length[tn]) > self._jump:
                raise SimulationError(
                    f"tendon {tn}: path length jumped by {1e3 * (length - self._last_length[tn]):.2f} mm at "
                    f"t = {t:.4f} s: the posture (MCP {math.degrees(theta[0]):.1f}, PIP {math.degrees(theta[1]):.1f}, "
                    f"DIP {math.degrees(theta[2]):.1f} deg) left the range its sheaves can wrap "
                    f"(hyperextension beyond the guide margin)", time=t, where=tn)
            self._last_length[tn] = length
            tension = m.rope_tension(tn)
            row[f"tension_{tn}"] = tension
            row[f"path_length_{tn}"] = length
            row[f"excursion_{tn}"] = m.initial_path_length[tn] - length
            if m.drive.mode == "length":
                row[f"shortening_{tn}"] = m.drive.shortening(tn, t)
            else:
                row[f"shortening_{tn}"] = m.initial_path_length[tn] + m.params.tendon.get(tn).slack - m.rope_rest_length(tn, t)
            row[f"slack_{tn}"] = 1.0 if tension <= SLACK_TENSION else 0.0
        tip = fingertip(m.params, theta)
        row["tip_x"], row["tip_y"] = float(tip[0]), float(tip[1])
        tau = m.passive_torques(t)
        for i, j in enumerate(JOINTS):
            row[f"torque_passive_{j}"] = float(tau[i])
        if not all(math.isfinite(v) for v in row.values()):
            raise SimulationError(f"non-finite state at t = {t:.4f} s (solver diverged)", time=t)
        self.time.append(t)
        for k, v in row.items():
            self.rows.setdefault(k, []).append(v)
        return row

    def result(self, scenario: str, stop_reason: str, params: Params, meta: dict | None = None) -> Result:
        return Result(scenario=scenario, time=np.array(self.time),
                      signals={k: np.array(v) for k, v in self.rows.items()}, stop_reason=stop_reason,
                      params=params, meta=meta or {})


def run_params(params: Params, scenario: str = "custom",
               customize: Callable[[FingerModel], None] | None = None) -> Result:
    """Simulate ``params`` with the constant-speed shortening of the paper until the stop rule.

    ``customize(model)`` may add Exudyn items to ``model.mbs`` before the solver starts (it must
    call ``model.mbs.Assemble()`` again if it adds any).
    """
    model = build_model(params)
    for tn in TENDONS:
        model.drive.v[tn] = params.tendon.get(tn).speed
    if customize is not None:
        customize(model)
    return run_model(model, scenario)


def run_model(model: FingerModel, scenario: str = "custom") -> Result:
    """Step an already built model (length drive set up in ``model.drive``) until the stop rule."""
    params = model.params
    sim = params.simulation
    stepper = Stepper(model)
    rec = Recorder(model)
    rec.sample(0.0)
    n_out = int(math.floor(sim.t_end / sim.output_interval + 1e-9))
    watched = range(3) if sim.stop_joint == "any" else [JOINTS.index(sim.stop_joint)]
    stop_rad = math.radians(sim.stop_angle_deg)
    reason = "t_end"
    try:
        for k in range(1, n_out + 1):
            t = k * sim.output_interval
            stepper.advance(t)
            row = rec.sample(stepper.t)
            if any(row[f"theta_{JOINTS[i]}"] >= stop_rad for i in watched):
                reason = "stop_angle"
                break
    except SimulationError as exc:
        exc.partial = rec.result(scenario, "error", params, {"error": str(exc)})
        raise
    finally:
        stepper.finalize()
    return rec.result(scenario, reason, params, {"model": model})


def simulate(scenario: str = "fig6-passive", params: Params | None = None,
             overrides: Mapping[str, Any] | None = None, **kw: Any) -> Result:
    """Run a registered scenario and return its :class:`Result`.

    ``overrides`` are dotted keys (``{"tendon.FDS.speed": 0.03}``); keyword arguments use ``__`` for
    the dots (``tendon__FDS__speed=0.03``).
    """
    merged = dict(overrides or {})
    merged.update(_kwargs_to_overrides(kw))
    resolved = scenario_params(scenario, params, merged)
    return run_params(resolved, scenario)
