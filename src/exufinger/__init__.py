"""exufinger: the Kamper, Hornby & Rymer (2002) index-finger model in Exudyn, with its tendons as data (FDS and
FDP in the paper preset, and the extensor EDC in the physiological one).

Data flow: :mod:`.params` (frozen dataclasses, packaged TOML defaults) -> :mod:`.model` (the Exudyn build)
-> :mod:`.simulation` (scenarios, stepper, runner) -> :class:`Result` (time plus named arrays) ->
:mod:`.studies` (reproduction, calibration, sweeps) and :mod:`.cosim` (the FMU side).

The names below are imported on first use, so that ``import exufinger`` does not pay for Exudyn until a
name that needs it is used.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.3.0"

_EXPORTS = {
    "FingerModel": "exufinger.model.build",
    "SimulationError": "exufinger.model.build",
    "build_model": "exufinger.model.build",
    "Stepper": "exufinger.simulation.stepper",
    "JOINTS": "exufinger.params",
    "ParameterError": "exufinger.params",
    "Params": "exufinger.params",
    "default_params": "exufinger.params",
    "load_params": "exufinger.params",
    "to_dict": "exufinger.params",
    "validate": "exufinger.params",
    "with_overrides": "exufinger.params",
    "with_numerics": "exufinger.params",
    "NUMERICS": "exufinger.params",
    "Result": "exufinger.simulation.result",
    "SIGNAL_UNITS": "exufinger.simulation.signals",
    "UnknownScenario": "exufinger.simulation.scenarios",
    "run_params": "exufinger.simulation.runner",
    "scenario_params": "exufinger.simulation.runner",
    "simulate": "exufinger.simulation.runner",
}

__all__ = [
    "FingerModel", "SimulationError", "build_model", "Stepper", "JOINTS", "ParameterError", "Params",
    "default_params", "load_params", "to_dict", "validate", "with_overrides", "with_numerics", "NUMERICS",
    "Result", "SIGNAL_UNITS",
    "UnknownScenario", "run_params", "scenario_params", "simulate", "__version__",
]  # fmt: skip

if TYPE_CHECKING:
    from exufinger.model.build import FingerModel, SimulationError, build_model
    from exufinger.params import (
        JOINTS,
        NUMERICS,
        ParameterError,
        Params,
        default_params,
        load_params,
        to_dict,
        validate,
        with_numerics,
        with_overrides,
    )
    from exufinger.simulation.result import Result
    from exufinger.simulation.runner import run_params, scenario_params, simulate
    from exufinger.simulation.scenarios import UnknownScenario
    from exufinger.simulation.signals import SIGNAL_UNITS
    from exufinger.simulation.stepper import Stepper


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'exufinger' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
