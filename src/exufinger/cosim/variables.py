"""The FMU's variables: inputs, outputs and parameters with causality, unit and description, their fixed
value references (the append-only registry ``data/fmu_variables.txt``) and the FMU's default parameters
and experiment. The pythonfmu / pythonfmu3 slaves only translate these into FMI variables."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from importlib import resources
from typing import Any, Mapping

from exufinger.params import JOINTS, SEGMENTS, Params, default_params, with_overrides
from exufinger.simulation.signals import fmi_unit, signals

TIME_TOLERANCE = 1e-9
"""Largest accepted mismatch [s] between a doStep's communication point and the finger's time."""

REGISTRY_RESOURCE = "fmu_variables.txt"
"""Package data file: every FMU variable name in value-reference order, append-only."""


def variable_registry() -> dict[str, int]:
    """FMU variable name -> its position in the append-only registry (:data:`REGISTRY_RESOURCE`): the order of
    the value references of every FMU, whichever exufinger built it."""

    text = resources.files("exufinger.data").joinpath(REGISTRY_RESOURCE).read_text(encoding="utf-8")
    names = [line.strip() for line in text.splitlines() if line.strip() and not line.startswith("#")]
    return {name: i for i, name in enumerate(names)}


FMU_TENDONS: tuple[str, ...] = tuple(
    name.split(".")[1] for name in variable_registry() if name.startswith("tendon.") and name.endswith(".speed")
)
"""The tendons every FMU has variables for, in registry order (FDS, FDP, EDC). Value references are fixed
forever, so an FMU whose parameters lack one of them (the paper preset has no EDC) keeps its variables,
inert: its inputs are ignored, its outputs 0 (false), its parameter 0. A tendon beyond these has no FMU
variables (add them at the registry's end: CONTRIBUTING.md)."""

_ABSENT = ", and without such a tendon in the FMU's parameters"


def input_descriptions(tendons: tuple[str, ...]) -> dict[str, tuple[str, str]]:
    """Input name -> (unit, description) of the FMU inputs of ``tendons``."""
    out: dict[str, tuple[str, str]] = {}
    for t in tendons:
        out[f"shortening_{t}"] = (
            "m",
            f"length drive: shortening of the {t} rope's proximal end relative to the start (positive pulls the "
            f"tendon in); ignored in the other drives, for a free tendon (tendon.{t}.length_drive){_ABSENT}",
        )
    for t in tendons:
        out[f"force_{t}"] = (
            "N",
            f"force drive: commanded {t} tension, negative values act as 0; ignored in the other drives{_ABSENT}",
        )
    for t in tendons:
        out[f"excitation_{t}"] = (
            "1",
            f"excitation drive: {t} muscle excitation, 0..1 (values outside act as the nearest end, with a "
            f"warning); ignored in the other drives{_ABSENT}",
        )
    for t in tendons:
        out[f"stimulation_{t}"] = (
            "mA",
            f"stimulation drive: {t} stimulation current, through the recruitment curve (stimulation.*) to the "
            f"excitation; negative values act as 0; ignored in the other drives{_ABSENT}",
        )
    return out


INPUTS: dict[str, tuple[str, str]] = input_descriptions(FMU_TENDONS)
"""Input name -> (unit, description)."""

OUTPUTS: dict[str, tuple[str, str, str]] = {
    s.name: (
        s.fmu,
        fmi_unit(s.unit) if s.fmu == "Real" else "",
        s.description + ("" if s.per in ("", "joint") else " (0 without such a tendon in the FMU's parameters)"),
    )
    for s in signals(FMU_TENDONS)
    if s.fmu
}
"""Output name -> (type, unit, description). The Real outputs are the signals of the same name of a
:class:`~exufinger.simulation.result.Result`; an FMU without one of :data:`FMU_TENDONS` in its parameters
outputs 0 (false) for that tendon's signals."""

PARAMETERS: dict[str, tuple[str, str]] = {
    "passive.enabled": ("fixed", "passive joint torques of eq. (1) on (false: paper Fig. 5)"),
    **{f"passive.{j}.scale": ("fixed", f"factor on the whole {j} passive torque (1 = paper Table 2)") for j in JOINTS},
    "passive.static_argument": (
        "fixed",
        "static torque at the joint angle minus the proximal joint angle "
        "('relative', the paper's text) or at the joint's own angle ('own')",
    ),
    "passive.history_sign": ("fixed", "Delta-theta = theta(t-d) - theta(t) ('paper') or the opposite ('damping')"),
    "passive.history_delay": ("fixed", "delay d of the Delta-theta term (paper: 5 ms)"),
    **{f"routing.pulleys.{s}": ("fixed", f"pulleys (guides and sheaves) on the {s} segment present") for s in SEGMENTS},
    **{
        f"routing.sheave_segment.{j}": (
            "fixed",
            f"segment that carries the {j} sheave (proximal or distal of the joint)",
        )
        for j in JOINTS
    },
    **{f"initial.{j}_deg": ("fixed", f"initial {j} flexion") for j in JOINTS},
    "rope.axial_stiffness": ("fixed", "rope axial stiffness EA"),
    "rope.axial_damping": ("fixed", "rope axial damping DA"),
    "simulation.step": (
        "fixed",
        "internal integration step: the fixed step, or the smallest adaptive one (a "
        "communication step is split into equal steps of at most this, or of the "
        "adaptive size)",
    ),
    "simulation.step_control": (
        "fixed",
        "'adaptive': steps from simulation.step up to the communication step, "
        "sized by a local error estimate; 'fixed': steps of simulation.step",
    ),
    "simulation.step_tolerance": (
        "fixed",
        "adaptive steps: local error estimate of the phalanx rotations the step size aims at",
    ),
    "simulation.newton_tolerance": ("fixed", "relative tolerance of each step's Newton iteration"),
    "simulation.rope_model": (
        "fixed",
        "Exudyn element of the ropes: 'moment_arm' (the reeving system's force "
        "law on the path length as the linear function of the joint angles that "
        "the joint sheaves give; needs a sheave at every joint a tendon crosses) or "
        "'reeving' (Exudyn's reeving system over the guides and sheaves, needed for "
        "the pulley-removal experiments), or 'auto' (moment-arm ropes for the tendons "
        "whose routing allows them, reeving systems for the others)",
    ),
    "simulation.chain": (
        "fixed",
        "Exudyn formulation of the phalanges: 'tree' (one kinematic tree over the three joint angles; needs "
        "moment-arm ropes only, and symbolic user functions with the passive torques on), 'bodies' (a rigid "
        "body per phalanx with revolute joints, the reference) or 'auto' (the tree where those allow it, else "
        "the bodies)",
    ),
    "simulation.user_functions": (
        "fixed",
        "passive torques and drive as Python user functions ('python', the "
        "reference) or exudyn.symbolic ones ('symbolic', faster, same results)",
    ),
    "simulation.stop_angle_deg": ("fixed", "flexion at which the FMU asks to end the simulation (if stop_at_angle)"),
    "simulation.stop_joint": ("fixed", "joint watched by the stop angle: any, MCP, PIP or DIP"),
    **{
        f"tendon.{t}.speed": (
            "tunable",
            f"length drive: constant {t} shortening speed added to the input "
            f"(s = shortening_{t} + integral of the speed); set 0 when the input "
            f"carries the whole shortening (0 without such a tendon; no effect for a free tendon, "
            f"tendon.{t}.length_drive)",
        )
        for t in FMU_TENDONS
    },
}
"""Parameter (dotted key of :class:`~exufinger.params.Params`) -> (variability, description)."""

FMU_NUMERICS: dict[str, Any] = {
    "simulation.user_functions": "symbolic",
    "simulation.step_control": "adaptive",
    "simulation.newton_tolerance": 1e-5,
    "simulation.rope_model": "moment_arm",
    "simulation.chain": "auto",
}
"""What an FMU built from the packaged defaults changes in them: the numerics that make it run faster
than real time. The model is the same (the moment-arm ropes are the reeving system's force law on the
same path length, see exufinger.model.ropes; the kinematic tree is the same chain in joint coordinates,
wherever the other settings allow it); docs/PERFORMANCE.md gives what this costs in accuracy."""


def fmu_default_params(preset: str = "paper") -> Params:
    """A packaged preset (:data:`exufinger.params.PRESETS`) with :data:`FMU_NUMERICS`: the parameters of an
    FMU built without ``--params`` (and of an :class:`FmuCore` without a base)."""
    return with_overrides(default_params(preset), FMU_NUMERICS)


FMU_PARAMETERS: dict[str, tuple[str, Any, str]] = {
    "drive": (
        "String",
        "length",
        "'length': the shortening inputs drive the ropes; 'force': the force inputs do; 'excitation': the "
        "muscles do, at the excitation inputs; 'stimulation': the muscles at the stimulation currents "
        "(start: drive.mode of the parameters the FMU was built from; their tables are not used)",
    ),
    "stop_at_angle": (
        "Boolean",
        True,
        "ask the master to end the simulation once the watched joint reaches "
        "simulation.stop_angle_deg (the paper's stop rule)",
    ),
}
"""FMU-only fixed parameters: name -> (type, start value, description)."""

UNITS: dict[str, tuple[dict[str, int], float]] = {
    "m": ({"m": 1}, 1.0),
    "m/s": ({"m": 1, "s": -1}, 1.0),
    "s": ({"s": 1}, 1.0),
    "N": ({"kg": 1, "m": 1, "s": -2}, 1.0),
    "N.m": ({"kg": 1, "m": 2, "s": -2}, 1.0),
    "N.s": ({"kg": 1, "m": 1, "s": -1}, 1.0),
    "rad": ({"rad": 1}, 1.0),
    "rad/s": ({"rad": 1, "s": -1}, 1.0),
    "deg": ({"rad": 1}, math.pi / 180.0),
    "1": ({}, 1.0),
    "mA": ({"A": 1}, 1e-3),
}
"""FMI unit name -> (SI base-unit exponents, factor to the base units)."""


@dataclass(frozen=True)
class Variable:
    """One FMU variable."""

    name: str
    type: str
    """'Real', 'Boolean' or 'String'."""
    causality: str
    """'parameter', 'input' or 'output'."""
    variability: str
    """'fixed', 'tunable', 'continuous' or 'discrete'."""
    unit: str
    """A key of :data:`UNITS`, '' for Boolean and String."""
    description: str


def parameter_value_and_unit(params: Params, key: str) -> tuple[Any, str]:
    """Value and unit of a dotted parameter key (a Mapping field lends its unit to its entries)."""
    obj: Any = params
    meta: Mapping[str, Any] = {}
    for part in key.split("."):
        if dataclasses.is_dataclass(obj):
            meta = {f.name: f for f in dataclasses.fields(obj)}[part].metadata
            obj = getattr(obj, part)
        else:
            obj = obj[part]
    return obj, fmi_unit(meta.get("unit", ""))


def _fmi_type(value: Any) -> str:
    if isinstance(value, bool):
        return "Boolean"
    if isinstance(value, str):
        return "String"
    return "Real"


def fmu_variables(params: Params | None = None) -> list[Variable]:
    """Every FMU variable in value-reference order: the order of the append-only registry
    (:func:`variable_registry`), so that an FMU built before a variable existed keeps its value references
    with a newer exufinger; every tendon of :data:`FMU_TENDONS` has its variables, in ``params`` or not.
    Raises RuntimeError for a variable the registry lacks."""
    params = params if params is not None else default_params()

    def present(key: str) -> bool:  # (the speed of a registry tendon the parameters lack: inert, 0)
        return not key.startswith("tendon.") or key.split(".")[1] in params.tendon

    def parameter(key: str, variability: str, description: str) -> Variable:
        value, unit = parameter_value_and_unit(params, key) if present(key) else (0.0, "m/s")
        kind = _fmi_type(value)
        return Variable(key, kind, "parameter", variability, unit if kind == "Real" else "", description)

    out = [parameter(key, *spec) for key, spec in PARAMETERS.items()]
    for name, (kind, _, description) in FMU_PARAMETERS.items():
        out.append(Variable(name, kind, "parameter", "fixed", "", description))
    for name, (unit, description) in INPUTS.items():
        out.append(Variable(name, "Real", "input", "continuous", unit, description))
    for name, (kind, unit, description) in OUTPUTS.items():
        out.append(Variable(name, kind, "output", "continuous" if kind == "Real" else "discrete", unit, description))
    order = variable_registry()
    unregistered = sorted({v.name for v in out} - set(order))
    if unregistered:
        raise RuntimeError(
            f"FMU variables missing from exufinger/data/{REGISTRY_RESOURCE} (append them at its end): "
            f"{', '.join(unregistered)}"
        )
    return sorted(out, key=lambda v: order[v.name])


def default_experiment(params: Params | None = None) -> tuple[float, float, float]:
    """(start, stop, communication step) [s] of the FMU's DefaultExperiment: the paper's Fig. 6 run, ended
    by the stop rule before ``simulation.t_end``, sampled every ``simulation.output_interval``."""
    sim = (params if params is not None else default_params()).simulation
    return 0.0, sim.t_end, sim.output_interval
