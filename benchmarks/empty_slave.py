"""The empty FMU of the FMU benchmark: a pythonfmu co-simulation slave whose doStep does nothing.

It has as many inputs and Real outputs as the finger FMU's length drive uses (its 2 length inputs, and
every Real output of exufinger.cosim.variables.OUTPUTS), so that its cost per communication step is what
the host (fmpy) and pythonfmu add to every step of any Python FMU with that interface, with and without
reading and writing the variables.
"""

import os

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real

from exufinger.cosim.variables import OUTPUTS
from exufinger.fmu.exufinger_fmu_startup import release_at_exit

# pythonfmu's exit-time use after free (docs/FMU.md, "Exit of any host"): the library's own clean-up, called first
release_at_exit(os.path.dirname(os.path.abspath(__file__)))

N_OUTPUTS = sum(kind == "Real" for kind, _, _ in OUTPUTS.values())


class ExufingerEmptyBenchmark(Fmi2Slave):
    description = "exufinger benchmark: an FMU whose doStep does nothing"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        for name in ("u1", "u2"):
            setattr(self, name, 0.0)
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous))
        for i in range(N_OUTPUTS):
            setattr(self, f"y{i}", 0.0)
            self.register_variable(Real(f"y{i}", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
