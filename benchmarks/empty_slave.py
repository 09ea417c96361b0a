"""The empty FMU of the FMU benchmark: a pythonfmu co-simulation slave whose doStep does nothing.

Its cost per doStep is what the host (fmpy) and pythonfmu add to every step of any Python FMU.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class ExufingerEmptyBenchmark(Fmi2Slave):
    description = "exufinger benchmark: an FMU whose doStep does nothing"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.y = 0.0
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        return True
