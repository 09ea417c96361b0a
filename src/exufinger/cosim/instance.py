"""One FMU instance: parameter and input values by FMU name, the lazily built co-simulation engine, and
the state machine of the FMI calls (initialization, steps, error state, saved states)."""

from __future__ import annotations

import math
import operator
from typing import Any, Callable, Mapping, Sequence

from exufinger.cosim.engine import FingerCoSim
from exufinger.cosim.variables import (
    FMU_PARAMETERS,
    FMU_TENDONS,
    INPUTS,
    PARAMETERS,
    fmu_default_params,
    fmu_variables,
    parameter_value_and_unit,
)
from exufinger.model.build import check_drive_mode
from exufinger.params import DRIVE_TABLE_RANGE, ParameterError, Params, with_overrides
from exufinger.simulation.runner import MAX_TENSION_N

MAX_STIMULATION_MA = DRIVE_TABLE_RANGE["stimulation"][1]
"""Largest stimulation input [mA] accepted (the range of the stimulation drive's tables)."""


def _output_picker(variables: Mapping[str, Any], names: tuple[str, ...]) -> Callable[[Mapping[str, Any]], tuple] | None:
    """``operator.itemgetter(*names)`` (a tuple of their values) if ``names`` are two or more outputs, else None."""
    if len(names) > 1 and all(n in variables and variables[n].causality == "output" for n in names):
        return operator.itemgetter(*names)
    return None


class FmuError(RuntimeError):
    """The FMU instance cannot continue: a failed step or model build left it in its error state."""


class FmuCore:
    """What one FMU instance holds: parameter and input values by FMU name, and the
    :class:`FingerCoSim`, built when first needed (outputs requested or initialization ends) from
    ``base`` with the parameter values applied. Fixed parameters are frozen once initialization ends.

    Errors, for the slaves to map to FMI statuses (every method raises, none crashes): :meth:`set` raises
    ValueError for a refused value (kept: the previous value); a refused input (not finite, or a force above
    MAX_TENSION_N) also makes :meth:`do_step` refuse until that input is set to an accepted value.
    :meth:`do_step` raises ValueError for a refused step (nothing computed) and :class:`FmuError` once a
    step or the model build failed: ``error`` then holds the reason and every later step is refused, until
    :meth:`set_state` restores a state (or the instance is reset, which makes a new one)."""

    def __init__(self, base: Params | None = None):
        self.base = base if base is not None else fmu_default_params()
        beyond = [t for t in self.base.tendons if t not in FMU_TENDONS]
        if beyond:
            raise ParameterError(
                [
                    f"tendon.{t}: the FMU has variables for the tendons {', '.join(FMU_TENDONS)} only (append {t}'s "
                    f"at the end of exufinger/data/fmu_variables.txt: CONTRIBUTING.md)"
                    for t in beyond
                ]
            )
        self.absent = tuple(t for t in FMU_TENDONS if t not in self.base.tendon)
        """The FMU tendons its parameters lack: their variables are inert (see FMU_TENDONS)."""
        self.variables = {v.name: v for v in fmu_variables(self.base)}
        self.values: dict[str, Any] = {
            key: 0.0 if self.absent_key(key) else parameter_value_and_unit(self.base, key)[0] for key in PARAMETERS
        }
        self.values.update({name: start for name, (_, start, _) in FMU_PARAMETERS.items()})
        self.values["drive"] = self.base.drive.mode  # an FMU built with drive.mode = 'excitation' starts so
        self.inputs: dict[str, float] = {name: 0.0 for name in INPUTS}
        self.initialized = False
        self.terminated = False
        """True after terminate: every doStep is refused (a reset makes a new instance)."""
        self.error: str | None = None
        """Why the instance is in its error state (None: it is not)."""
        self.refused_inputs: dict[str, str] = {}
        """Input name -> message, for inputs whose last value was refused (not finite)."""
        self._cosim: FingerCoSim | None = None
        self._output_pickers: dict[tuple[str, ...], Callable[[Mapping[str, Any]], tuple] | None] = {}
        """:meth:`get_many`'s :func:`_output_picker` per tuple of names."""

    def absent_key(self, key: str) -> bool:
        """True for a parameter of a tendon the parameters lack (``tendon.EDC.speed`` of the paper preset)."""
        return key.startswith("tendon.") and key.split(".")[1] in self.absent

    def params(self) -> Params:
        """The model parameters: ``base`` with the FMU's parameter values."""
        return self._resolved({key: self.values[key] for key in PARAMETERS if not self.absent_key(key)})

    def _resolved(self, values: Mapping[str, Any]) -> Params:
        # the FMU samples at its communication points, so simulation.output_interval (a library setting that
        # must be a multiple of the step) follows simulation.step
        values = dict(values)
        if "simulation.step" in values:
            values["simulation.output_interval"] = values["simulation.step"]
        return with_overrides(self.base, values)

    @property
    def cosim(self) -> FingerCoSim:
        if self._cosim is None:
            self._cosim = FingerCoSim(self.params(), drive=self.values["drive"])
            self._push()
        return self._cosim

    @property
    def time(self) -> float:
        return self._cosim.time if self._cosim is not None else 0.0

    def _push(self) -> None:
        cosim = self._cosim
        assert cosim is not None
        for name, value in self.inputs.items():
            if name in cosim.inputs:  # (an absent tendon's inputs are ignored)
                cosim.set_input(name, value)
        for tn in cosim.tendons:
            cosim.speed[tn] = float(self.values[f"tendon.{tn}.speed"])

    def get(self, name: str) -> Any:
        var = self.variables[name]
        if var.causality == "parameter":
            return self.values[name]
        if var.causality == "input":
            return self.inputs[name]
        if self._cosim is None and self.error is not None:  # no model to read: the error was logged already
            return math.nan if var.type == "Real" else False
        return self.cosim.outputs[name]

    def get_many(self, names: Sequence[str]) -> list[Any]:
        """:meth:`get` of each of ``names``, with the outputs computed once."""
        key, pickers = tuple(names), self._output_pickers
        if key not in pickers:
            if len(pickers) >= 256:  # (a master that reads ever other sets of variables)
                pickers.clear()
            pickers[key] = _output_picker(self.variables, key)
        pick = pickers[key]
        if pick is not None and (self._cosim is not None or self.error is None):
            # a master's usual call: the same outputs at every communication point
            return list(pick(self.cosim.outputs))
        outputs = None
        out = []
        for name in names:
            var = self.variables[name]
            if var.causality == "parameter":
                out.append(self.values[name])
            elif var.causality == "input":
                out.append(self.inputs[name])
            elif self._cosim is None and self.error is not None:
                out.append(math.nan if var.type == "Real" else False)
            else:
                if outputs is None:
                    outputs = self.cosim.outputs
                out.append(outputs[name])
        return out

    def set(self, name: str, value: Any) -> str | None:
        """Set a parameter or input. Raises ValueError for a refused value; returns a warning message for
        an accepted value worth a warning (a force input turning negative, which acts as 0), else None."""
        var = self.variables[name]
        if var.causality == "output":
            raise ValueError(f"{name} is an output")
        if var.causality == "input":
            return self._set_input(name, float(value))
        if var.variability == "fixed":
            if self.initialized:
                raise ValueError(f"{name} is a fixed parameter: it cannot change after initialization")
            self._check(name, value)
            self.values[name] = value
            self._cosim = None  # rebuilt with the new value when next needed
            return None
        self._check(name, float(value))
        self.values[name] = float(value)
        if self._cosim is not None:
            self._push()
        return None

    def _set_input(self, name: str, value: float) -> str | None:
        problem = _input_problem(name, value)
        if problem is not None:
            message = (
                f"input {name} = {value!r}: {problem}; refused (it keeps {self.inputs[name]!r}), "
                f"and doStep is refused until {name} is set to an accepted value"
            )
            self.refused_inputs[name] = message
            raise ValueError(message)
        self.refused_inputs.pop(name, None)
        warning = _input_warning(name, value, self.inputs[name])
        self.inputs[name] = value
        if self._cosim is not None and name in self._cosim.inputs:
            self._cosim.set_input(name, value)
        return warning

    def _check(self, name: str, value: Any) -> None:
        """Raise ValueError (ParameterError) for a value the model would refuse."""
        if self.absent_key(name):
            if value != 0.0:
                tendon = name.split(".")[1]
                raise ValueError(
                    f"{name} = {value!r}: this FMU's parameters have no {tendon} tendon (its variables are inert: "
                    f"build the FMU with one, e.g. exufinger fmu build --preset physiological)"
                )
        elif name in PARAMETERS:
            kept = {k: self.values[k] for k in PARAMETERS if not self.absent_key(k)}
            self._resolved({**kept, name: value})
        elif name == "drive":
            check_drive_mode(value)
        elif name == "stop_at_angle" and not isinstance(value, bool):
            raise ValueError(f"stop_at_angle = {value!r}: expected true or false")

    def _built_cosim(self) -> FingerCoSim:
        """:attr:`cosim`, or the error state (FmuError) if the model cannot be built."""
        try:
            return self.cosim
        except Exception as exc:
            self.error = f"the model could not be built from the parameters: {exc}"
            raise FmuError(self.error) from exc

    def exit_initialization_mode(self) -> None:
        self.initialized = True
        if self.error is not None:
            raise FmuError(self.error)
        self._built_cosim()

    def do_step(self, t: float, dt: float) -> None:
        if not self.initialized or self.terminated:
            raise ValueError(
                "doStep refused: "
                + (
                    "the FMU is terminated; reset it to run again"
                    if self.terminated
                    else "initialization has not ended (exitInitializationMode)"
                )
            )
        if self.error is not None:
            raise FmuError(
                f"doStep refused: the FMU is in its error state ({self.error}); reset it or restore a saved state"
            )
        if self.refused_inputs:
            raise ValueError("doStep refused: " + "; ".join(self.refused_inputs.values()))
        cosim = self._built_cosim()
        cosim.check_step(t, dt)  # a refused step changes nothing
        try:
            cosim.do_step(t, dt)
        except Exception as exc:
            self.error = f"the step from t = {t!r} s by {dt!r} s failed: {exc}"
            raise FmuError(self.error) from exc

    @property
    def stop_requested(self) -> bool:
        """True when the FMU should ask the master to end the simulation."""
        return bool(self.values["stop_at_angle"]) and self._cosim is not None and self._cosim.stop_reached

    def get_state(self) -> dict[str, Any]:
        return {
            "values": dict(self.values),
            "inputs": dict(self.inputs),
            "initialized": self.initialized,
            "error": self.error,
            "cosim": None if self._cosim is None else self._cosim.get_state(),
        }

    def set_state(self, state: Mapping[str, Any]) -> None:
        """Restore a state of :meth:`get_state`, error state included: restoring a state saved before a
        failure ends the error state; a failed restore starts it."""
        try:
            self._set_state(state)
        except Exception as exc:
            self.error = f"the FMU state could not be restored: {exc}"
            raise FmuError(self.error) from exc
        self.error = state.get("error")
        self.refused_inputs = {}

    def _set_state(self, state: Mapping[str, Any]) -> None:
        rebuild = self._cosim is None or dict(state["values"]) != self.values
        self.values, self.inputs = dict(state["values"]), dict(state["inputs"])
        self.initialized = state["initialized"]
        if state["cosim"] is None:
            self._cosim = None
            return
        if rebuild:
            self._cosim = None
        self.cosim.set_state(state["cosim"])


def _input_problem(name: str, value: float) -> str | None:
    """Why an input value is refused, or None."""
    if not math.isfinite(value):
        return "not finite"
    if name.startswith("force_") and value > MAX_TENSION_N:
        return f"more than a tendon can carry (at most {MAX_TENSION_N:g} N)"
    if name.startswith("stimulation_") and value > MAX_STIMULATION_MA:
        return f"more than the recruitment curve is meant for (at most {MAX_STIMULATION_MA:g} mA)"
    return None


def _input_warning(name: str, value: float, previous: float) -> str | None:
    """The warning for an accepted input value that acts as another (only when it starts to), or None."""
    if name.startswith("force_") and value < 0 <= previous:
        return (
            f"input {name} = {value!r} N is negative: the force drive applies 0 N while it stays "
            f"negative (a rope cannot push)"
        )
    if name.startswith("stimulation_") and value < 0 <= previous:
        return f"input {name} = {value!r} mA is negative: it acts as 0 mA while it stays negative"
    if name.startswith("excitation_") and not 0.0 <= value <= 1.0 and 0.0 <= previous <= 1.0:
        end = 0.0 if value < 0.0 else 1.0
        return f"input {name} = {value!r} is outside 0..1: the muscle is excited at {end:g} while it stays outside"
    return None
