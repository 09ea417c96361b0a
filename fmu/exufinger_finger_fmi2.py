"""exufinger finger as an FMI 2.0 co-simulation slave (pythonfmu): a thin shell over exufinger.cosim.FmuCore.

Built by ``exufinger fmu build --fmi 2``; the module name is unique so that it can share a process with
the FMI 3 slave. The FMU runs in the host's Python, which must have exufinger installed (docs/FMU.md).
"""

import ctypes
import math
from functools import partial
from pathlib import Path

# In a C++ host, pythonfmu wraps every FMI call in PyGILState_Ensure/Release, so the calling thread's
# Python thread state is created and destroyed per call, while pybind11 (exudyn) remembers the one it saw
# at import and later waits for the GIL on it: a deadlock. One extra Ensure keeps this thread's state alive.
ctypes.pythonapi.PyGILState_Ensure()

from pythonfmu import Boolean, DefaultExperiment, Fmi2Causality, Fmi2Slave, Fmi2Variability, Real, String  # noqa: E402
from pythonfmu.enums import Fmi2Status  # noqa: E402

import exufinger  # noqa: E402
from exufinger.cosim import FmuCore, default_experiment, fmu_variables  # noqa: E402
from exufinger.fmu_tools import (PARAMS_RESOURCE, complete_fmi2_description, load_resource_params,  # noqa: E402
                                  packed_variable_problems)

TYPES = {"Real": Real, "Boolean": Boolean, "String": String}
FALLBACK = {"Real": math.nan, "Boolean": False, "String": ""}
"""Value returned by a getter that failed (after logging the error)."""

# Every method pythonfmu calls catches its exceptions: pythonfmu turns an uncaught one into fmi2Fatal and
# drops the Python object, after which the next call on the instance can crash the host. pythonfmu gives a
# slave two statuses besides fatal: a setter, getter or mode change returns fmi2OK (a refused value is
# logged with status error), doStep returns fmi2OK (True) or fmi2Discard (False, logged).


class ExufingerFingerFMI2(Fmi2Slave):
    author = "exufinger developers"
    description = ("Index finger driven by FDS and FDP (Kamper, Hornby & Rymer 2002) as an Exudyn multibody "
                   "model; see docs/FMU.md of exufinger")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        base = load_resource_params(Path(self.resources) / PARAMS_RESOURCE)
        self.version = exufinger.__version__
        self.core = FmuCore(base)
        start, stop, step = default_experiment(base)
        self.default_experiment = DefaultExperiment(start_time=start, stop_time=stop, step_size=step)
        for var in fmu_variables(base):
            setter = None if var.causality == "output" else partial(self._set, var.name)
            self.register_variable(TYPES[var.type](
                var.name, causality=Fmi2Causality[var.causality], variability=Fmi2Variability[var.variability],
                description=var.description, getter=partial(self._get, var.name, FALLBACK[var.type]),
                setter=setter))
        # an FMU packed by an exufinger with other variables: its value references would read other variables
        problems = packed_variable_problems(self.resources, {vr: v.name for vr, v in self.vars.items()})
        if problems:
            self.core.error = problems[0]

    def _log(self, message, status):
        # pythonfmu passes the message to the FMI 2 logger as its printf format: escape %
        self.log(str(message).replace("%", "%%"), status)

    def _get(self, name, fallback):
        try:
            return self.core.get(name)
        except Exception as exc:
            self._log(f"{name} could not be read: {exc}", Fmi2Status.error)
            return fallback

    def _set(self, name, value):
        # refused values are reported (status error) and ignored, not fatal (see above)
        try:
            warning = self.core.set(name, value)
        except Exception as exc:
            self._log(str(exc), Fmi2Status.error)
            return
        if warning:
            self._log(warning, Fmi2Status.warning)

    def exit_initialization_mode(self):
        try:
            self.core.exit_initialization_mode()
        except Exception as exc:  # the error state: every doStep is refused
            self._log(str(exc), Fmi2Status.error)

    def do_step(self, current_time, step_size):
        # fmi2Discard for every step that did not complete: refused (bad inputs or communication point; then
        # nothing changed), failed (the FMU is then in its error state and refuses every later step) or the
        # stop request. The stop is requested one call after the step that reached the stop angle: pythonfmu
        # reports a refused step as ending at current_time, and the outputs already show the stop posture
        try:
            if self.core.stop_requested:
                return False
            self.core.do_step(current_time, step_size)
        except Exception as exc:
            self._log(str(exc), Fmi2Status.error)
            return False
        return True

    def _get_fmu_state(self):
        try:
            return self.core.get_state()
        except Exception as exc:
            self._log(f"the FMU state could not be saved: {exc}", Fmi2Status.error)
            return None

    def _set_fmu_state(self, state):
        try:
            self.core.set_state(state)
        except Exception as exc:
            self._log(str(exc), Fmi2Status.error)

    def to_xml(self, model_options=dict()):
        return complete_fmi2_description(super().to_xml(model_options), fmu_variables(self.core.base))
