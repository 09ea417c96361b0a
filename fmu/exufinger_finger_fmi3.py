"""exufinger finger FMU, FMI 3.0 co-simulation: the start-up script that pythonfmu3 imports in the host's Python.

It loads the slave class from the exufinger that built the FMU (``exufinger_fmu_startup`` beside this file: the
build environment's paths, the import on a helper thread, a stand-in that explains a failure instead of crashing
the host). The module name differs per FMI version, so FMI 2 and FMI 3 instances can share a process.
"""

from exufinger_fmu_startup import slave_class

Fmi3Slave = slave_class(3, __file__)


class ExufingerFingerFMI3(Fmi3Slave):  # type: ignore[valid-type, misc]
    """The exufinger index finger (Kamper, Hornby & Rymer 2002); docs/FMU.md of exufinger."""
