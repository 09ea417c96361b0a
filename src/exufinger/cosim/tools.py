"""Build and check the finger FMU: ``exufinger fmu build`` and ``exufinger fmu check``.

The slave sources are the top-level ``fmu/`` folder, installed as the package ``exufinger.fmu`` (one module
per FMI version, each a thin shell over :class:`exufinger.cosim.instance.FmuCore`); :func:`build_fmu` packs one
with pythonfmu (FMI 2.0) or pythonfmu3 (FMI 3.0) and stores the complete parameter set it was built with in
the FMU's resources, so that the FMU keeps its numbers when the package defaults change. See docs/FMU.md.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
import zipfile
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable
from xml.etree.ElementTree import Element, SubElement

from exufinger.fmu.exufinger_fmu_startup import HOST_RECORD, host_record
from exufinger.params import Params, to_toml

if TYPE_CHECKING:
    from exufinger.cosim.variables import Variable

PARAMS_RESOURCE = "exufinger_params.toml"
"""File in the FMU's resources folder with the parameter set the FMU was built from."""
SLAVES = {2: "exufinger_finger_fmi2.py", 3: "exufinger_finger_fmi3.py"}
"""FMI version -> the FMU's start-up script in the package folder exufinger/fmu."""
STARTUP = "exufinger_fmu_startup.py"
"""The start-up module beside the scripts, packed with them (see its docstring)."""
EXIT_PROBLEMS = 1


def slave_source(fmi: int) -> Path:
    """Path of the slave source for FMI version ``fmi`` (2 or 3)."""
    if fmi not in SLAVES:
        raise ValueError(f"FMI version must be 2 or 3, not {fmi!r}")
    return Path(str(resources.files("exufinger.fmu").joinpath(SLAVES[fmi])))


def _child(element: Any, tag: str) -> Any:
    """The first ``tag`` child of an XML element (ValueError naming it if there is none)."""
    child = element.find(tag)
    if child is None:
        raise ValueError(f"modelDescription.xml: no <{tag}> in <{element.tag}>")
    return child


def packed_variable_problems(resources: str | Path, registered: dict[int, str]) -> list[str]:
    """Problems of an unzipped FMU whose model description (beside its ``resources`` folder) does not
    give its variables the value references the running slave registered (``registered``: value reference
    -> name): an FMU built by an exufinger whose variables were in another order. The description may
    lack variables registered after its own (an FMU built before they were appended). Empty when there is
    no description (while the FMU is built)."""
    from xml.etree import ElementTree

    md = Path(resources).parent / "modelDescription.xml"
    if not md.is_file():
        return []
    variables = _child(ElementTree.parse(md).getroot(), "ModelVariables")
    packed = sorted((int(v.get("valueReference", "")), v.get("name")) for v in variables if v.get("valueReference"))
    wrong = [
        f"{name} (value reference {vr}; this exufinger has {registered.get(vr)!r} there)"
        for vr, name in packed
        if registered.get(vr) != name
    ]
    if not wrong:
        return []
    return [
        f"the FMU was built by exufinger with other variables than this exufinger "
        f"{_version()} has: {', '.join(wrong[:3])}{' ...' if len(wrong) > 3 else ''}; rebuild it with "
        f"`exufinger fmu build`"
    ]


def _version() -> str:
    from exufinger import __version__

    return __version__


def build_script_fmu(
    script: str | Path, out: str | Path, fmi: int = 2, project_files: Iterable[Path] = (), **options: Any
) -> Path:
    """Pack the pythonfmu (``fmi`` = 2) or pythonfmu3 (3) slave ``script`` into an FMU. ``out`` is the
    .fmu file to write or a directory (the file is then named after the slave class). ``options`` are
    the builder's capability flags, e.g. ``canGetAndSetFMUstate=True``. Returns the FMU path."""
    script = Path(script)
    out = Path(out)
    if fmi == 2:
        from pythonfmu import FmuBuilder
    elif fmi == 3:
        from pythonfmu3 import FmuBuilder
    else:
        raise ValueError(f"FMI version must be 2 or 3, not {fmi!r}")
    saved_path = list(sys.path)
    had_modules = set(sys.modules)
    try:
        with tempfile.TemporaryDirectory(prefix="exufinger-fmu-") as tmp:
            built = Path(FmuBuilder.build_FMU(script, dest=tmp, project_files=list(project_files), **options))
            target = (
                out
                if out.suffix.lower() == ".fmu" and out.name.lower() != ".fmu" and not out.is_dir()
                else out / built.name
            )
            target.parent.mkdir(parents=True, exist_ok=True)
            _replace_atomically(built, target)
    finally:
        # the builders import the slave and put its folder on sys.path: leave this process as it was,
        # so that an FMU loaded here later imports its own packed copy
        sys.path[:] = saved_path
        for name in {script.stem, Path(STARTUP).stem} - had_modules:
            sys.modules.pop(name, None)
    return target


def _replace_atomically(source: Path, target: Path) -> None:
    """Put the file ``source`` at ``target`` with :func:`exufinger.simulation.files.replace_atomically`:
    ``target`` is either the old file or the complete new one (synced to disk), never a part."""
    from exufinger.simulation.files import replace_atomically

    def copy_synced(tmp: str) -> None:
        with open(tmp, "wb") as dst, open(source, "rb") as src:
            shutil.copyfileobj(src, dst)
            dst.flush()
            os.fsync(dst.fileno())

    replace_atomically(target, copy_synced)


def build_fmu(out: str | Path, fmi: int = 2, params: Params | None = None) -> Path:
    """Build the finger FMU for FMI ``fmi`` (2 or 3) from ``params`` (if None:
    :func:`~exufinger.cosim.variables.fmu_default_params`, the package defaults with the FMU's numerics) into
    ``out`` (a .fmu file or a directory). Returns the FMU path. Raises ParameterError for parameters the
    model cannot be built from (e.g. pulleys removed with the moment-arm ropes of the FMU's numerics)."""
    from exufinger.cosim.variables import fmu_default_params
    from exufinger.params import ParameterError
    from exufinger.simulation.runner import start_problems

    params = params if params is not None else fmu_default_params()
    # the FMU asks to stop at the stop angle by default: a posture already past it is no experiment
    problems = start_problems(params)
    if problems:
        raise ParameterError(problems)
    with tempfile.TemporaryDirectory(prefix="exufinger-params-") as tmp:
        params_file = Path(tmp) / PARAMS_RESOURCE
        params_file.write_text(to_toml(params), encoding="utf-8")
        record_file = Path(tmp) / HOST_RECORD
        record_file.write_text(json.dumps(host_record(), indent=1), encoding="utf-8")
        if fmi == 2:
            options = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}
        else:
            options = {
                "canGetAndSetFMUState": True,
                "canSerializeFMUState": True,
                "canHandleVariableCommunicationStepSize": True,
            }
        startup = slave_source(fmi).with_name(STARTUP)
        return build_script_fmu(slave_source(fmi), out, fmi, [params_file, record_file, startup], **options)


def register_real_variables(slave: Any, variables: list[Variable]) -> None:
    """Register ``variables`` (all Real) on a pythonfmu FMI 2 ``slave`` under their names, with causality,
    variability and description (the unit comes with :func:`complete_fmi2_description`)."""
    from pythonfmu import Fmi2Causality, Fmi2Variability, Real

    for var in variables:
        slave.register_variable(
            Real(
                var.name,
                causality=Fmi2Causality[var.causality],
                variability=Fmi2Variability[var.variability],
                description=var.description,
            )
        )


def complete_fmi2_description(
    root: Element, variables: list[Variable], units: dict[str, tuple[dict[str, int], float]] | None = None
) -> Element:
    """Add what pythonfmu's FMI 2.0 modelDescription lacks: UnitDefinitions and the ``unit`` of every
    Real, and the InitialUnknowns (every output is calculated during initialization). ``units``: name ->
    (SI base-unit exponents, factor), by default :data:`exufinger.cosim.variables.UNITS`."""
    if units is None:
        from exufinger.cosim.variables import UNITS

        units = UNITS

    used = sorted({v.unit for v in variables if v.unit})
    cosim = _child(root, "CoSimulation")
    unit_defs = Element("UnitDefinitions")
    for name in used:
        exponents, factor = units[name]
        unit = SubElement(unit_defs, "Unit", name=name)
        attrs = {k: str(e) for k, e in exponents.items()}
        if factor != 1.0:
            attrs["factor"] = repr(factor)
        if attrs:
            SubElement(unit, "BaseUnit", attrs)
    root.insert(list(root).index(cosim) + 1, unit_defs)
    by_name = {v.name: v for v in variables}
    outputs = []
    for index, sv in enumerate(_child(root, "ModelVariables"), start=1):
        var = by_name.get(sv.get("name", ""))
        if var is not None and var.unit:
            _child(sv, "Real").set("unit", var.unit)
        if sv.get("causality") == "output":
            outputs.append(index)
    structure = _child(root, "ModelStructure")
    if outputs:
        initial = SubElement(structure, "InitialUnknowns")
        for index in outputs:
            SubElement(initial, "Unknown", index=str(index))
    return root


SMOKE_COMMANDS = {"force": ("force_", 1.0), "excitation": ("excitation_", 0.05), "stimulation": ("stimulation_", 10.0)}
"""The constant command (input name prefix, value: N, 1, mA) of :func:`check_fmu`'s smoke run of an FMU that
starts in that drive."""


def check_fmu(path: str | Path) -> list[str]:
    """Problems of the FMU at ``path`` (empty list: none): ``fmpy validate``, a description and unit on every
    variable, a DefaultExperiment, and a smoke run of the DefaultExperiment (in a force or muscle drive with
    the constant command of :data:`SMOKE_COMMANDS`) that must stay finite and flex a joint by more than 1 deg."""
    from fmpy import read_model_description
    from fmpy.validation import validate_fmu

    path = Path(path)
    if path.is_dir():
        return [f"{path}: a folder, not an FMU file (give the .fmu file)"]
    if not path.is_file():
        return [f"{path}: no such file"]
    if not zipfile.is_zipfile(path):
        return ["not an FMU (not a zip archive)"]
    try:
        problems = [f"fmpy validate: {p}" for p in validate_fmu(str(path))]
    except Exception as exc:  # a damaged archive or description: a problem to report, not a traceback
        return [f"not a readable FMU ({type(exc).__name__}: {exc})"]
    if problems:
        return problems
    md = read_model_description(str(path))
    for v in md.modelVariables:
        if not v.description:
            problems.append(f"variable {v.name}: no description")
        if v.type in ("Real", "Float64") and v.causality != "independent" and not v.unit:
            problems.append(f"variable {v.name}: no unit")
    if md.defaultExperiment is None:
        return problems + ["no DefaultExperiment"]
    return problems + _smoke_run_problems(path, md)


def _smoke_run_problems(path: Path, md: Any) -> list[str]:
    """Problems of a run of the DefaultExperiment of the FMU at ``path`` (model description ``md``)."""
    from fmpy import simulate_fmu

    drive = next((v.start for v in md.modelVariables if v.name == "drive"), "length")
    command = SMOKE_COMMANDS.get(str(drive))
    signal = None
    if command is not None:  # the FMU starts in a drive its DefaultExperiment leaves at rest: give it a command
        import numpy as np

        prefix, value = command
        inputs = [v.name for v in md.modelVariables if v.causality == "input"]
        row = (0.0, *[value if n.startswith(prefix) else 0.0 for n in inputs])
        signal = np.array([row], dtype=[("time", float)] + [(n, float) for n in inputs])
    try:
        result = simulate_fmu(str(path), output_interval=float(md.defaultExperiment.stepSize or 1e-3), input=signal)
    except Exception as exc:  # any failure of the FMU or its host is a problem to report, not a crash
        return [f"smoke run of the DefaultExperiment failed: {exc}"]
    names = [n for n in result.dtype.names if n.startswith("theta_")]
    if len(result) < 2 or not names:
        return [f"smoke run returned {len(result)} samples and outputs {result.dtype.names}"]
    problems = []
    for name in result.dtype.names:
        if result[name].dtype.kind == "f" and not all(math.isfinite(x) for x in result[name]):
            problems.append(f"smoke run: {name} is not finite")
    moved = max(abs(math.degrees(result[n][-1] - result[n][0])) for n in names)
    if moved <= 1.0:
        problems.append(f"smoke run: the DefaultExperiment flexed no joint by more than 1 deg (max {moved:.3f} deg)")
    return problems


def fmu_host_record(path: str | Path) -> dict[str, Any]:
    """The record of the environment the FMU at ``path`` was built in (``resources/exufinger_host.json``:
    exufinger and Python versions, the site directories it imports from, its shared libpython). Raises
    ValueError for a file that is not an exufinger FMU with such a record."""
    if not Path(path).is_file():  # a FIFO would block, a folder is no FMU
        raise ValueError(f"{path}: no such file (or not a regular file)")
    try:
        with zipfile.ZipFile(path) as z:
            data = json.loads(z.read(f"resources/{HOST_RECORD}"))
    except (OSError, KeyError, ValueError, RecursionError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path}: not an exufinger FMU with a build record ({type(exc).__name__}: {exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: the build record is not a table")
    for key in ("libpython", "base_prefix"):
        if data.get(key) is not None and not isinstance(data[key], str):
            raise ValueError(f"{path}: the build record's {key} is not a path")
    if data.get("libpython") and not data.get("base_prefix"):
        raise ValueError(f"{path}: the build record names a libpython but not the Python home (base_prefix)")
    return data


def cxx_host_environment(record: dict[str, Any]) -> dict[str, str]:
    """What a C++ master must set to run an FMU with this build record: the building Python's libpython
    preloaded (the FMU's binary takes the Python symbols from the process) and that Python's home, whose
    standard library must match the library (pythonfmu's FMI 2 binary would otherwise take the standard
    library of the first ``python3`` on PATH, e.g. another installation's). Empty if the building Python has
    no shared libpython (then no C++ master can run the FMU)."""
    if not record.get("libpython"):
        return {}
    return {"LD_PRELOAD": record["libpython"], "PYTHONHOME": record["base_prefix"]}


# ----------------------------------------------------------------------------------------------
# command line
