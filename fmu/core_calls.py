"""What the FMI 2 and FMI 3 slaves share: every call they forward to their :class:`exufinger.cosim.instance.FmuCore`
catches its exceptions and logs them with a status, never raising.

pythonfmu and pythonfmu3 turn an uncaught exception into Fatal and drop the Python object, after which
the next call on the instance can crash the host. They let a setter, getter or mode change return only
OK, so a refused value is logged with status error and ignored. doStep differs between the versions and
stays in each slave.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any, Callable

import exufinger
from exufinger.cosim.instance import FmuCore
from exufinger.cosim.tools import PARAMS_RESOURCE, packed_variable_problems
from exufinger.cosim.variables import default_experiment, fmu_default_params
from exufinger.fmu.exufinger_fmu_startup import read_record
from exufinger.params import Params, load_params

FALLBACK = {"Real": math.nan, "Boolean": False, "String": ""}
"""Value returned by a getter that failed (after logging the error)."""
AUTHOR = "exufinger developers"
DESCRIPTION = (
    "Index finger driven by its tendons (FDS and FDP, and the extensor EDC of the physiological preset; "
    "Kamper, Hornby & Rymer 2002) as an Exudyn multibody model; see docs/FMU.md of exufinger"
)


def _release(version: str) -> tuple[int, ...] | None:
    """The release numbers of a version string without trailing zeros ('1.0.0' and '1.0' -> (1,); '0.2.0rc1'
    and '0.2.0.dev1' -> (0, 2)); None if it starts with no number."""
    match = re.match(r"\d+(?:\.\d+)*", version.strip())
    if match is None:
        return None
    numbers = [int(n) for n in match.group(0).split(".")]
    while len(numbers) > 1 and numbers[-1] == 0:
        numbers.pop()
    return tuple(numbers)


def version_note(built: str | None, running: str) -> tuple[str | None, bool]:
    """(message, fatal) for an FMU built by exufinger ``built`` running with exufinger ``running``: None when
    they are the same (or ``built`` is unknown: an FMU from before the record); a warning when the running
    release is the same or newer (its packed parameters and variables are kept, docs/FMU.md); fatal when it
    is older, which cannot know what a newer exufinger packed."""
    if not built or built == running:
        return None, False
    b, r = _release(built), _release(running)
    if b is not None and r is not None and r >= b:
        return (
            f"this FMU was built by exufinger {built} and runs with exufinger {running}: it keeps its packed "
            f"parameters and variables (docs/FMU.md); rebuild it to use the running model"
        ), False
    return (
        f"this FMU was built by exufinger {built}, but the host's Python has exufinger {running}: install "
        f"exufinger {built} or newer there, or rebuild the FMU with `exufinger fmu build`"
    ), True


VALUE_TYPES = {
    "real": "Real",
    "integer": "Integer",
    "boolean": "Boolean",
    "string": "String",
    "float64": "Float64",
    "int32": "Int32",
    "int64": "Int64",
    "uint64": "UInt64",
}
"""pythonfmu(3) getter/setter suffix -> variable class name, also the FMI function's spelling (fmi2GetReal,
fmi3GetUInt64)."""
FALLBACK_BY_KIND = {
    "Real": math.nan,
    "Float64": math.nan,
    "Integer": 0,
    "Int32": 0,
    "Int64": 0,
    "UInt64": 0,
    "Boolean": False,
    "String": "",
}
CONVERT = {
    "Real": float,
    "Float64": float,
    "Integer": int,
    "Int32": int,
    "Int64": int,
    "UInt64": int,
    "Boolean": bool,
    "String": str,
}
"""How pythonfmu(3) converts a getter's value per variable type (its ``get_<type>``)."""
REFUSED_STATE = "exufinger_refused_state"
"""Key of the stand-in state that :meth:`CoreCalls._fmu_state_from_bytes` returns for bytes it refuses."""
STATE_KEYS = {"values", "inputs", "initialized", "error", "cosim"}
"""Keys every state of :meth:`exufinger.cosim.instance.FmuCore.get_state` has."""


def _guarded_get(name: str, kind: str) -> Any:
    """A getter for pythonfmu's ``get_<name>`` that answers a refused value reference (unknown, another type)
    with the fallback value and a logged error instead of an exception, which pythonfmu would make fatal."""

    def get(self: Any, vrs: list[int]) -> list[Any]:
        names = self._names_of(kind, vrs)
        if names is not None:  # the usual call: every value reference is one of this type's
            return self._get_many(names, kind)
        base = getattr(super(CoreCalls, self), f"get_{name}")
        problems = [(vr, self._refusal(vr, kind, False)) for vr in vrs]
        if not any(why for _, why in problems):
            return base(vrs)
        out = []
        for vr, why in problems:
            if why:
                self._log(f"get{kind} refused: {why}", self.ERROR)
                out.append(FALLBACK_BY_KIND[kind])
            else:
                out.extend(base([vr]))
        return out

    return get


def _guarded_set(name: str, kind: str) -> Any:
    """A setter for pythonfmu's ``set_<name>`` that refuses (logs, ignores) value references it cannot set
    (unknown, another type, an output) instead of raising; the others are set."""

    def set_(self: Any, vrs: list[int], values: list[Any]) -> None:
        vrs, values = list(vrs), list(values)
        known = self._names(kind, True)
        if all(isinstance(vr, int) and vr in known for vr in vrs):  # the usual call: straight to the core
            for vr, value in zip(vrs, values):
                self._set(known[vr], value)
            return None
        base = getattr(super(CoreCalls, self), f"set_{name}")
        refused = {i: self._refusal(vr, kind, True) for i, vr in enumerate(vrs)}
        if not any(refused.values()):
            return base(vrs, values)
        for i, why in refused.items():
            if why:
                self._log(f"set{kind} refused: {why}", self.ERROR)
            else:
                base([vrs[i]], [values[i]])
        return None

    return set_


class CoreCalls:
    """Mixin for a pythonfmu(3) slave with a ``core`` (FmuCore). The slave class sets ``ERROR`` and
    ``WARNING`` to its FMI version's statuses and may override :meth:`_log`."""

    ERROR: Any
    WARNING: Any
    # provided by the pythonfmu(3) slave class this is mixed into
    vars: dict[int, Any]
    resources: str
    log: Callable[..., None]

    def _log(self, message: Any, status: Any) -> None:
        self.log(str(message), status)

    def _start_core(self, experiment_type: Any) -> Params:
        """Make the :class:`FmuCore` from the parameters packed in the FMU's resources, set the version and
        the DefaultExperiment (``experiment_type``: the pythonfmu(3) DefaultExperiment class); returns the
        parameters. Never raises: packed parameters that cannot be read, or an FMU built by a newer exufinger,
        put the core in its error state (logged; the variables are then those of the packaged defaults)."""
        resources = Path(self.resources)
        self.version = exufinger.__version__
        errors = []
        message, fatal = version_note((read_record(str(resources)) or {}).get("exufinger"), exufinger.__version__)
        if fatal:
            errors.append(message)
        elif message:
            self._log(message, self.WARNING)
        try:
            base = load_params(resources / PARAMS_RESOURCE)
        except Exception as exc:
            base = fmu_default_params()
            errors.append(
                f"the FMU's packed parameters (resources/{PARAMS_RESOURCE}) cannot be used: {exc}; "
                f"rebuild the FMU with `exufinger fmu build`"
            )
        self.core = FmuCore(base)
        for error in errors:
            self._log(error, self.ERROR)
        if errors:
            self.core.error = errors[0]
        start, stop, step = default_experiment(base)
        self.default_experiment = experiment_type(start_time=start, stop_time=stop, step_size=step)
        return base

    def _check_packed_variables(self, resources: str | Path) -> None:
        """Put the core in its error state if the FMU's packed description gives its variables other value
        references than this slave registered (an FMU packed by an exufinger with other variables)."""
        problems = packed_variable_problems(resources, {vr: v.name for vr, v in self.vars.items()})
        if problems and self.core.error is None:  # a reason found at start-up (e.g. the version) comes first
            self.core.error = problems[0]

    def _names(self, kind: str, setting: bool) -> dict[int, str]:
        """Value reference -> name of the variables of type ``kind`` (settable ones with ``setting``): the
        value references :meth:`_refusal` lets through, looked up once (the variables are fixed)."""
        cache = self.__dict__.setdefault("_exufinger_names", {})
        key = (kind, setting)
        if key not in cache:  # (the slave's own variables, FMI 3's `time`, keep pythonfmu's getters)
            cache[key] = {
                vr: var.name
                for vr, var in self.vars.items()
                if type(var).__name__ == kind
                and not (setting and var.setter is None)
                and var.name in self.core.variables
            }
        return cache[key]

    def _names_of(self, kind: str, vrs: Any) -> tuple[str, ...] | None:
        """The names of the variables of type ``kind`` with value references ``vrs``, or None if one of them
        is not one (unknown, another type, not an int). A master reads the same value references at every
        communication point: their names are looked up once per tuple of them."""
        cache = self.__dict__.setdefault("_exufinger_names_of", {})
        try:
            key = (kind, tuple(vrs))
            names = cache.get(key)
        except TypeError:  # (unhashable value references)
            return None
        if names is None:
            known = self._names(kind, False)
            if not all(type(vr) is int and vr in known for vr in key[1]):
                return None
            if len(cache) >= 256:  # (a master that reads ever other sets of variables)
                cache.clear()
            names = cache[key] = tuple(known[vr] for vr in key[1])
        return names

    def _get_many(self, names: tuple[str, ...], kind: str) -> list[Any]:
        """The values of the variables ``names`` (all of type ``kind``), as pythonfmu's getters give them;
        one by one through :meth:`_get` (which logs) if the core cannot answer them together."""
        convert = CONVERT[kind]
        try:
            return list(map(convert, self.core.get_many(names)))
        except Exception:
            return [convert(self._get(n, FALLBACK_BY_KIND[kind])) for n in names]

    def _get(self, name: str, fallback: Any) -> Any:
        try:
            return self.core.get(name)
        except Exception as exc:
            self._log(f"{name} could not be read: {exc}", self.ERROR)
            return fallback

    def _set(self, name: str, value: Any) -> None:
        # refused values are reported (status error) and ignored, not fatal
        try:
            warning = self.core.set(name, value)
        except Exception as exc:
            self._log(exc, self.ERROR)
            return
        if warning:
            self._log(warning, self.WARNING)

    def exit_initialization_mode(self) -> None:
        try:
            self.core.exit_initialization_mode()
        except Exception as exc:  # the error state: every doStep is refused
            self._log(exc, self.ERROR)

    def _get_fmu_state(self) -> Any:
        try:
            return self.core.get_state()
        except Exception as exc:
            self._log(f"the FMU state could not be saved: {exc}", self.ERROR)
            return None

    def _set_fmu_state(self, state: Any) -> None:
        if isinstance(state, dict) and REFUSED_STATE in state:
            self.core.error = state[REFUSED_STATE]
            self._log(state[REFUSED_STATE], self.ERROR)
            return
        try:
            self.core.set_state(state)
        except Exception as exc:
            self._log(exc, self.ERROR)

    @staticmethod
    def _fmu_state_from_bytes(data: bytes) -> Any:
        # called on the class; pythonfmu makes an exception here fatal: bytes that are no state of this FMU give
        # a stand-in state, which setFMUstate refuses with a logged error
        try:
            state = json.loads(bytes(data).decode("utf-8"))
            if not isinstance(state, dict) or not STATE_KEYS <= set(state):
                raise ValueError("not a serialized state of the exufinger FMU")
        except Exception as exc:
            return {
                REFUSED_STATE: f"the FMU state could not be deserialized ({len(data)} bytes): {exc}; the FMU is "
                f"in its error state until a valid state is restored or it is reset"
            }
        return state

    def terminate(self) -> None:
        self.core.terminated = True

    def _refusal(self, vr: Any, expected: str, setting: bool) -> str | None:
        """Why a get or set of value reference ``vr`` as type ``expected`` must be refused, or None."""
        var = self.vars.get(vr) if isinstance(vr, int) else None
        if var is None:
            return f"no variable has value reference {vr!r}"
        kind = type(var).__name__
        if kind != expected:
            return f"value reference {vr} is {var.name}, a {kind}, not a {expected}"
        if setting and var.setter is None:
            return f"{var.name} is an {var.causality.name} and cannot be set"
        return None


for _name, _kind in VALUE_TYPES.items():
    setattr(CoreCalls, f"get_{_name}", _guarded_get(_name, _kind))
    setattr(CoreCalls, f"set_{_name}", _guarded_set(_name, _kind))
