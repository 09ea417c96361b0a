"""exufinger finger FMU, FMI 2.0 co-simulation: the start-up script that pythonfmu imports in the host's Python.

It loads the slave class from the exufinger that built the FMU (``exufinger_fmu_startup`` beside this file: the
build environment's paths, the import on a helper thread, a stand-in that explains a failure instead of crashing
the host). The module name differs per FMI version, so FMI 2 and FMI 3 instances can share a process.
"""

from exufinger_fmu_startup import KEPT_NAMESPACES, slave_class

if locals() is not globals():
    # pythonfmu 0.7 (FMI 2) runs this file a second time at every instantiation, with the module's namespace as
    # globals, and then releases one reference to that namespace that it never took (Py_DECREF of the borrowed
    # PyModule_GetDict). Without this one the namespace is freed while the module still uses it, and the host
    # crashes when Python finalizes (ecos: 17 of 20 runs).
    KEPT_NAMESPACES.append(globals())
Fmi2Slave = slave_class(2, __file__)


class ExufingerFingerFMI2(Fmi2Slave):  # type: ignore[valid-type, misc]
    """The exufinger index finger (Kamper, Hornby & Rymer 2002); docs/FMU.md of exufinger."""
