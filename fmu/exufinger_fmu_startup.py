"""Start-up of the finger FMU inside its host's Python, packed into the FMU's resources beside the slave script.

Standard library only: this module runs before it is known whether the host's Python can import exufinger.

1. **Finding the environment.** ``exufinger fmu build`` records where the building interpreter found its
   packages (:data:`HOST_RECORD`: its site directories and other ``sys.path`` entries, its Python version).
   An embedded interpreter (a C++ master) usually starts without them, and a ``PYTHONPATH`` entry is not a
   site directory, so the ``.pth`` import hooks of an editable install would not run. If the host cannot
   import exufinger itself, :func:`add_build_paths` adds the recorded site directories with
   :func:`site.addsitedir` (which runs their ``.pth`` files) and the other entries as they are, in front of
   the host's own packages, if the host runs the same Python version. (The interpreter itself, libpython and
   its home, must be the building one: a C++ master sets them, see ``exufinger fmu host``.)
2. **Importing on a helper thread.** pybind11 (exudyn's binding layer) remembers, per OS thread, the Python
   thread state it saw when its first module was imported. pythonfmu creates and deletes the calling thread's
   thread state around every FMI call of a C++ master, so a remembered state would dangle and the next call
   into exudyn would wait forever for it. The slave's modules are therefore imported on a short-lived thread
   of their own (:func:`import_module`); the threads of the FMI calls are then unknown to pybind11, which
   uses their current thread state. The extra ``PyGILState_Ensure`` of earlier slaves, which kept such a
   state alive instead, made the host hang at exit (``threading._shutdown`` waits for it) and is gone.
3. **A clean exit.** pythonfmu (0.7, FMI 2) and pythonfmu3 (0.3, FMI 3) keep the interpreter's owner in a static
   ``std::shared_ptr`` of the FMU's shared library, which ``exit()`` destroys first, and then the library's ELF
   destructor (``finalizePythonInterpreter``) assigns to the destroyed pointer: a use after free (valgrind:
   "Invalid read ... finalizePythonInterpreter", a block freed in ``__run_exit_handlers``), which corrupts the
   heap and now and then aborts the host at its exit ("corrupted double-linked list"). :func:`release_at_exit`
   calls the library's own ``finalizePythonInterpreter`` from a Python ``atexit`` handler, which runs before
   both (in a Python host at the interpreter's end; in a C++ master inside the ``Py_Finalize`` that the static
   destructor starts), so both later calls find an empty pointer.
4. **Never crashing the host.** If the slave cannot be imported (exufinger, exudyn or numpy missing, another
   Python), :func:`slave_class` returns a stand-in slave that answers every value reference, logs why and
   what to do through the FMI logger with status error (and once to standard error), and refuses every step;
   the host keeps running.
"""

from __future__ import annotations

import _thread
import atexit
import glob
import importlib
import importlib.util
import json
import os
import site
import sys
from typing import Any

HOST_RECORD = "exufinger_host.json"
"""File in the FMU's resources with the building interpreter's paths and versions (:func:`host_record`)."""
KEPT_NAMESPACES: list[dict[str, Any]] = []
"""References held for the FMI 2 start-up script's namespace (see exufinger_finger_fmi2.py)."""
REQUIRED = ("exufinger", "exudyn", "numpy")
"""Top-level packages the slave needs, named in the message when one is missing."""
SLAVE_MODULES = {2: "exufinger.fmu.fmi2", 3: "exufinger.fmu.fmi3"}
"""FMI version -> module of the installed exufinger that holds the slave class ``FingerSlave``."""


def host_record() -> dict[str, Any]:
    """This interpreter's versions and where it imports packages from, as :data:`HOST_RECORD` holds them: its
    site directories, the other ``sys.path`` entries that modules now loaded came from (e.g. a ``PYTHONPATH``
    entry), and its shared libpython (what a C++ master preloads), if it has one."""
    import sysconfig

    site_dirs = [d for d in site.getsitepackages() if os.path.isdir(d)]
    user_site = site.getusersitepackages() if site.ENABLE_USER_SITE else None
    if user_site and os.path.isdir(user_site):
        site_dirs.append(user_site)
    stdlib = {os.path.realpath(sysconfig.get_path(name)) for name in ("stdlib", "platstdlib")}
    # the sys.path entries that top-level modules now loaded were found in (a package: its folder's parent)
    found = set()
    for name, module in list(sys.modules.items()):
        file = getattr(module, "__file__", None)
        if "." in name or not file or getattr(module, "__spec__", None) is None:  # a script run as __main__
            continue
        folder = os.path.dirname(os.path.abspath(file))
        found.add(os.path.dirname(folder) if hasattr(module, "__path__") else folder)
    paths = []
    for entry in dict.fromkeys(os.path.abspath(p) for p in sys.path if p):
        real = os.path.realpath(entry)
        if (
            entry in found
            and entry not in site_dirs
            and not any(real == s or real.startswith(s + os.sep) for s in stdlib)
        ):
            paths.append(entry)
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    # LDLIBRARY (libpython3.X.so) may come only with a -dev package; INSTSONAME (libpython3.X.so.1.0) is the library
    names = [sysconfig.get_config_var(k) or "" for k in ("LDLIBRARY", "INSTSONAME")]
    libpython = next(
        (os.path.join(libdir, n) for n in names if ".so" in n and os.path.isfile(os.path.join(libdir, n))), None
    )
    version: str | None
    try:
        from exufinger import __version__ as version
    except ImportError:
        version = None
    return {
        "exufinger": version,
        "python": sys.version.split()[0],
        "cache_tag": sys.implementation.cache_tag,
        "executable": sys.executable,
        "prefix": sys.prefix,
        "base_prefix": sys.base_prefix,
        "libpython": libpython,
        "site_dirs": site_dirs,
        "paths": paths,
    }


def read_record(resources: str) -> dict[str, Any] | None:
    """The host record in ``resources``, or None (an FMU built before it existed, or an unreadable file)."""
    try:
        with open(os.path.join(resources, HOST_RECORD), encoding="utf-8") as f:
            record = json.load(f)
    except (OSError, ValueError):
        return None
    return record if isinstance(record, dict) else None


def add_build_paths(record: dict[str, Any] | None, keep_first: str | None = None) -> list[str]:
    """Make the packages of the interpreter that built the FMU importable here: put the recorded paths that
    this interpreter lacks in front of ``sys.path`` (after ``keep_first``, the FMU's resources folder, if it
    leads). Nothing is added for another Python version (its compiled modules cannot load here). Returns the
    entries added."""
    if not record or record.get("cache_tag") != sys.implementation.cache_tag:
        return []
    before = list(sys.path)
    for d in _strings(record.get("site_dirs")):
        if d not in sys.path and os.path.isdir(d):
            site.addsitedir(d)
    for p in _strings(record.get("paths")):
        if p not in sys.path and os.path.isdir(p):
            sys.path.append(p)
    known = set(before)
    added = [p for p in sys.path if p not in known]
    # pythonfmu puts the resources folder first (pythonfmu3 with a trailing slash): keep it there
    lead = 1 if keep_first is not None and before and os.path.normpath(before[0]) == os.path.normpath(keep_first) else 0
    sys.path[:] = before[:lead] + added + [p for p in sys.path[lead:] if p in known]
    return added


def _strings(value: Any) -> list[str]:
    """The strings of a record entry that should be a list of strings (anything else: none)."""
    return [v for v in value if isinstance(v, str)] if isinstance(value, list) else []


def import_module(name: str) -> Any:
    """Import ``name``: on a short-lived thread of its own if exudyn is not imported yet (see the module
    docstring), else here. Raises what the import raised."""
    if "exudyn" in sys.modules:
        return importlib.import_module(name)
    outcome: dict[str, Any] = {}
    done = _thread.allocate_lock()
    done.acquire()

    def run() -> None:
        try:
            outcome["module"] = importlib.import_module(name)
        except BaseException as exc:  # handed to the importing thread
            outcome["error"] = exc
        finally:
            done.release()

    _thread.start_new_thread(run, ())
    done.acquire()
    if "error" in outcome:
        raise outcome["error"]
    return outcome["module"]


RELEASED: set[str] = set()
"""Shared libraries (real paths) whose ``finalizePythonInterpreter`` :func:`release_at_exit` has registered."""


def fmu_libraries(resources: str) -> list[str]:
    """The shared libraries of this process that belong to the FMU unpacked around ``resources``: every
    ``binaries/*/*.so`` beside it that is loaded (real paths)."""
    import ctypes

    found = []
    for path in sorted(glob.glob(os.path.join(os.path.dirname(resources), "binaries", "*", "*.so"))):
        try:
            ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY)  # only a handle to a library already loaded
        except OSError:
            continue
        found.append(os.path.realpath(path))
    return found


def release_at_exit(resources: str) -> list[str]:
    """Register, once per library, an ``atexit`` call of ``finalizePythonInterpreter`` of the FMU's loaded
    shared libraries (see the module docstring, item 3). Returns the libraries newly registered."""
    import ctypes

    added = []
    for path in fmu_libraries(resources):
        if path in RELEASED:
            continue
        try:
            release = ctypes.CDLL(path, mode=os.RTLD_NOLOAD | os.RTLD_LAZY).finalizePythonInterpreter
        except (OSError, AttributeError):  # a library without it (another FMU build) needs nothing
            continue
        release.restype = None
        release.argtypes = []
        atexit.register(release)
        RELEASED.add(path)
        added.append(path)
    return added


def slave_class(fmi: int, script: str) -> type:
    """The slave class for FMI version ``fmi`` (2 or 3), found from the start-up script at path ``script``:
    exufinger's ``FingerSlave``, or a stand-in that explains why it could not be loaded."""
    resources = os.path.dirname(os.path.abspath(script))
    release_at_exit(resources)
    record = read_record(resources)
    # a host that has exufinger keeps its own sys.path; any other gets the build environment's packages
    added = [] if importlib.util.find_spec("exufinger") is not None else add_build_paths(record, keep_first=resources)
    try:
        return import_module(SLAVE_MODULES[fmi]).FingerSlave
    except BaseException as exc:  # noqa: BLE001 - whatever failed, the host gets a message instead of a crash
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        message = unavailable_message(exc, record, added)
    # also where a person sees it: pythonfmu passes FMI 2 log messages on only when the master enabled logging
    os.write(2, f"{message}\n".encode("utf-8", "replace"))
    try:
        return unavailable_slave(fmi, message)
    except BaseException:
        # not even the stand-in loads (this Python's standard library is broken or another one's): the host
        # gets no FMU
        os.write(2, b"exufinger FMU: the stand-in slave could not be loaded either\n")
        raise


def unavailable_message(exc: BaseException, record: dict[str, Any] | None, added: list[str]) -> str:
    """Why the slave could not be loaded and what to do, in one paragraph."""
    host = f"Python {sys.version.split()[0]} at {sys.prefix}"
    missing = [name for name in REQUIRED if importlib.util.find_spec(name) is None]
    what = f"{', '.join(missing)} {'is' if len(missing) == 1 else 'are'} not installed" if missing else "import failed"
    text = (
        f"exufinger FMU: the finger model cannot be loaded in this host: {what} ({host}; {type(exc).__name__}: {exc})."
    )
    if record is None:
        return (
            text + " The FMU carries no record of the environment it was built in: install exufinger "
            "(with exudyn and numpy) into the host's Python, or rebuild the FMU with `exufinger fmu build`."
        )
    built = (
        f" The FMU was built by exufinger {record.get('exufinger')} with Python {record.get('python')} "
        f"at {record.get('prefix')}"
    )
    if os.path.realpath(sys.base_prefix) != os.path.realpath(str(record.get("base_prefix"))):
        built += (
            f" (home {record.get('base_prefix')}; this embedded Python's home is {sys.base_prefix}: a C++ master "
            f"must set PYTHONHOME={record.get('base_prefix')} and preload that Python's libpython, as "
            f"`exufinger fmu host FMU` prints)"
        )
    if record.get("cache_tag") != sys.implementation.cache_tag:
        return (
            text + built + ", another Python than the host's, so its packages were not used. Run the FMU "
            "with that Python (a C++ master: preload its libpython, see docs/FMU.md), install exufinger "
            "into the host's Python, or rebuild the FMU with the host's Python."
        )
    missing = [d for d in record.get("site_dirs", []) + record.get("paths", []) if not os.path.isdir(d)]
    where = (
        f"; of its package folders these no longer exist: {', '.join(missing)}"
        if missing
        else f"; its package folders were searched ({', '.join(added) or 'already on sys.path'})"
    )
    return (
        text + built + where + ". Reinstall exufinger in that environment, or rebuild the FMU "
        "with `exufinger fmu build` in an environment that has exufinger, exudyn and numpy."
    )


def unavailable_slave(fmi: int, message: str) -> type:
    """A slave class for FMI version ``fmi`` whose instances log ``message`` with status error, return NaN,
    false, 0 or '' from every getter, ignore every setter and refuse every step (FMI 2: Discard, FMI 3:
    Error). It derives from the pythonfmu(3) slave class packed in the FMU (standard library only)."""
    if fmi == 2:
        from pythonfmu import Fmi2Slave as Base
        from pythonfmu.enums import Fmi2Status as Status
    else:
        from pythonfmu3 import Fmi3Slave as Base
        from pythonfmu3 import Fmi3Status as Status
        from pythonfmu3 import Fmi3StepResult

    text = message.replace("%", "%%") if fmi == 2 else message  # pythonfmu's FMI 2 logger takes a printf format

    class FingerUnavailable(Base):
        def __init__(self, **kwargs: Any) -> None:
            super().__init__(**kwargs)
            self.log(text, Status.error)

        def do_step(self, current_time: float, step_size: float) -> Any:
            self.log(f"doStep refused: {text}", Status.error)
            return False if fmi == 2 else Fmi3StepResult(status=Status.error)

        set_real = set_integer = set_boolean = set_string = _ignore
        set_float64 = set_int32 = set_int64 = set_uint64 = _ignore
        get_real = get_float64 = _constant(float("nan"))
        get_integer = get_int32 = get_int64 = get_uint64 = _constant(0)
        get_boolean = _constant(False)
        get_string = _constant("")

        def _get_fmu_state(self) -> dict[str, Any]:
            return {}

        @staticmethod
        def _fmu_state_from_bytes(data: bytes) -> dict[str, Any]:
            return {}

        def _set_fmu_state(self, state: Any) -> None:
            return None

    return FingerUnavailable


def _ignore(self: Any, vrs: Any, values: Any = None) -> None:
    return None


def _constant(value: Any) -> Any:
    """A getter that returns ``value`` for every value reference."""
    return lambda self, vrs: [value] * len(vrs)
