"""What the FMI 2 and FMI 3 slaves share: every call they forward to their :class:`exufinger.cosim.FmuCore`
catches its exceptions and logs them with a status, never raising.

pythonfmu and pythonfmu3 turn an uncaught exception into Fatal and drop the Python object, after which
the next call on the instance can crash the host. They let a setter, getter or mode change return only
OK, so a refused value is logged with status error and ignored. doStep differs between the versions and
stays in each slave.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import exufinger
from exufinger.cosim import FmuCore, default_experiment
from exufinger.fmu_tools import PARAMS_RESOURCE, load_resource_params, packed_variable_problems
from exufinger.params import Params

FALLBACK = {"Real": math.nan, "Boolean": False, "String": ""}
"""Value returned by a getter that failed (after logging the error)."""
AUTHOR = "exufinger developers"
DESCRIPTION = ("Index finger driven by FDS and FDP (Kamper, Hornby & Rymer 2002) as an Exudyn multibody "
               "model; see docs/FMU.md of exufinger")


class CoreCalls:
    """Mixin for a pythonfmu(3) slave with a ``core`` (FmuCore). The slave class sets ``ERROR`` and
    ``WARNING`` to its FMI version's statuses and may override :meth:`_log`."""

    ERROR: Any
    WARNING: Any

    def _log(self, message: Any, status: Any) -> None:
        self.log(str(message), status)

    def _start_core(self, experiment_type: Any) -> Params:
        """Make the :class:`FmuCore` from the parameters packed in the FMU's resources, set the version and
        the DefaultExperiment (``experiment_type``: the pythonfmu(3) DefaultExperiment class); returns the
        parameters."""
        base = load_resource_params(Path(self.resources) / PARAMS_RESOURCE)
        self.version = exufinger.__version__
        self.core = FmuCore(base)
        start, stop, step = default_experiment(base)
        self.default_experiment = experiment_type(start_time=start, stop_time=stop, step_size=step)
        return base

    def _check_packed_variables(self, resources: str | Path) -> None:
        """Put the core in its error state if the FMU's packed description gives its variables other value
        references than this slave registered (an FMU packed by an exufinger with other variables)."""
        problems = packed_variable_problems(resources, {vr: v.name for vr, v in self.vars.items()})
        if problems:
            self.core.error = problems[0]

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
        try:
            self.core.set_state(state)
        except Exception as exc:
            self._log(exc, self.ERROR)
