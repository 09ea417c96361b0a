"""The finger as an FMI 3.0 co-simulation slave (pythonfmu3): a thin shell over
:class:`exufinger.cosim.instance.FmuCore`.

The FMU's start-up script ``exufinger_finger_fmi3.py`` loads :class:`FingerSlave` from the installed
exufinger (see ``exufinger_fmu_startup``) and names its subclass after the FMU. Built by
``exufinger fmu build --fmi 3``.
"""

from functools import partial
from types import SimpleNamespace

from pythonfmu3 import (
    Boolean,
    DefaultExperiment,
    Float64,
    Fmi3Causality,
    Fmi3Slave,
    Fmi3Status,
    Fmi3StepResult,
    Fmi3Variability,
    String,
    Unit,
)

from exufinger.cosim.variables import UNITS, fmu_variables
from exufinger.fmu.core_calls import AUTHOR, DESCRIPTION, FALLBACK, CoreCalls

TYPES = {"Real": Float64, "Boolean": Boolean, "String": String}

# The calls forwarded to the core catch every exception (exufinger.fmu.core_calls); doStep returns the
# status of its Fmi3StepResult.


class FingerSlave(CoreCalls, Fmi3Slave):
    ERROR, WARNING = Fmi3Status.error, Fmi3Status.warning

    def update_discrete_states(self) -> SimpleNamespace:
        """fmi3UpdateDiscreteStates: the finger has no discrete states, so nothing needs an update and no event
        is due (pythonfmu3 reads these attribute names; without this method the call was fatal)."""
        return SimpleNamespace(
            discreteStatesNeedUpdate=False,
            terminateSimulation=False,
            nominalContinuousStatesChanged=False,
            valuesOfContinuousStatesChanged=False,
            nextEventTimeDefined=False,
            nextEventTime=0.0,
        )

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.author, self.description = AUTHOR, DESCRIPTION
        base = self._start_core(DefaultExperiment)
        variables = fmu_variables(base)
        used = {v.unit for v in variables if v.unit}
        self.register_units(
            [Unit(name, factor=factor, **exponents) for name, (exponents, factor) in UNITS.items() if name in used]
        )
        self.register_variable(
            Float64(
                "time",
                causality=Fmi3Causality.independent,
                variability=Fmi3Variability.continuous,
                description="simulation time [s]",
                getter=lambda: self.core.time,
            )
        )
        for var in variables:
            extra = {"unit": var.unit} if var.type == "Real" else {}
            setter = None if var.causality == "output" else partial(self._set, var.name)
            self.register_variable(
                TYPES[var.type](
                    var.name,
                    causality=Fmi3Causality[var.causality],
                    variability=Fmi3Variability[var.variability],
                    description=var.description,
                    getter=partial(self._get, var.name, FALLBACK[var.type]),
                    setter=setter,
                    **extra,
                )
            )
        self._check_packed_variables(self.resources)

    def do_step(self, current_time, step_size):
        # fmi3Error for every step that did not complete: refused (bad inputs or communication point; then
        # nothing changed) or failed (the FMU is then in its error state and refuses every later step)
        try:
            self.core.do_step(current_time, step_size)
            return Fmi3StepResult(terminateSimulation=self.core.stop_requested)
        except Exception as exc:
            self._log(exc, self.ERROR)
            return Fmi3StepResult(status=Fmi3Status.error)
