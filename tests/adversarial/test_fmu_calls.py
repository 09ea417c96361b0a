"""FMI call sequences that used to crash the host (pythonfmu makes a Python exception fatal, and the next call
on the dropped instance segfaults): each runs in a process of its own through fmpy's low-level API, so a crash
is a failing test; each must log an error (or refuse the step) and leave the instance usable."""

import sys
import textwrap
from pathlib import Path

import pytest
from fmi_slave import VERSIONS
from hosts import run

PRELUDE = """
import math, sys
sys.path.insert(0, {tests!r})
from fmi_slave import DISCARD, ERROR, OK, Slave
s = Slave({fmu!r}, log=True)
vr = {{name: v.valueReference for name, v in s.vars.items()}}
v3 = s.v3
def errors():
    return [m for status, m in s.messages() if status == ERROR]
def check(condition, what):
    if not condition:
        print("FAILED:", what, flush=True)
        sys.exit(1)
"""
EPILOGUE = """
check(s.step(s.t, 1e-3) in (OK,) or "error state" in " ".join(errors()), "the instance answers afterwards")
s.close()
print("clean end", flush=True)
"""

CASES = {
    "set an output": """
        (s.fmu.setFloat64 if v3 else s.fmu.setReal)([vr["theta_PIP"]], [1.0])
        check(any("theta_PIP is an output and cannot be set" in m for m in errors()), "logged")
        check(s.step(0.0, 1e-3) == OK, "steps on")
        s.t = 1e-3
        """,
    "get an unknown value reference": """
        values = (s.fmu.getFloat64 if v3 else s.fmu.getReal)([vr["theta_PIP"], 99999])
        check(math.isnan(values[1]) and not math.isnan(values[0]), values)
        check(any("no variable has value reference 99999" in m for m in errors()), "logged")
        """,
    "get and set with the wrong type": """
        values = (s.fmu.getFloat64 if v3 else s.fmu.getReal)([vr["drive"]])
        check(math.isnan(values[0]), values)
        s.fmu.setBoolean([vr["initial.PIP_deg"]], [True])
        found = errors()
        check(any("drive" in m and "String" in m for m in found), found)
        check(any("initial.PIP_deg" in m and "Boolean" in m for m in found), found)
        """,
    "restore junk state bytes": """
        for junk in (b"", b"\\x00\\xff junk", b'{"values": {}'):
            state = s.deserialize(junk)
            s.set_state(state)
            check(any("could not be deserialized" in m for m in errors()), junk)
            check(s.step(s.t, 1e-3) == (ERROR if v3 else DISCARD), "refused while the state is bad")
            s.messages()
            s.reset()
        """,
    "a tiny communication step": """
        before = s.get(["theta_PIP"])[0]
        check(s.step(0.0, 1e-12) == OK and not errors(), "a step below the time resolution is a quiet no-op")
        check(s.get(["theta_PIP"])[0] == before, "nothing computed")
        check(s.step(1e-12, 1e-3) == OK, "the master's next communication point, 1e-12 s on, works")
        check(s.step(1e-3 + 1e-12, 1e-3) == OK, "and the one after")
        s.t = 2e-3 + 1e-12
        """,
    "update discrete states": """
        if v3:  # (FMI 3 only) the finger has no discrete states: nothing to update, no event due
            result = s.fmu.updateDiscreteStates()
            check(not any(result[:5]), result)
            check(not errors(), errors())
        """,
    "doStep before initialization and after terminate": """
        s.reset()
        s.close()
        s = Slave({fmu!r}, log=True, initialize=False)
        check(s.step(0.0, 1e-3) == (ERROR if v3 else DISCARD), "refused before initialization")
        check(any("initialization has not ended" in m for m in errors()), "logged")
        s.init()
        check(s.step(0.0, 1e-3) == OK, "steps once initialized")
        s.fmu.terminate()
        check(s.step(1e-3, 1e-3) == (ERROR if v3 else DISCARD), "refused after terminate")
        check(any("terminated" in m for m in errors()), "logged")
        s.fmu.freeInstance()
        import shutil; shutil.rmtree(s.unzipdir, ignore_errors=True)
        print("clean end", flush=True)
        sys.exit(0)
        """,
}


@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("fmi", VERSIONS)
def test_a_bad_call_is_refused_and_the_host_survives(fmus, fmi, case):
    tests = str(Path(__file__).parents[1])
    script = (
        PRELUDE.format(tests=tests, fmu=str(fmus[fmi]))
        + textwrap.dedent(CASES[case]).replace("{fmu!r}", repr(str(fmus[fmi])))
        + EPILOGUE
    )
    proc = run([sys.executable, "-c", script])
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "clean end" in proc.stdout, out[-3000:]


THREAD = """
import sys, threading
sys.path.insert(0, {tests!r})
from fmi_slave import Slave

def work():
    s = Slave({fmu!r})
    s.advance(5)
    s.close()

worker = threading.Thread(target=work)
worker.start()
worker.join()
print("clean end", flush=True)
"""


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_instance_made_and_freed_on_another_thread_leaves_a_clean_exit(fmus, fmi):
    script = THREAD.format(tests=str(Path(__file__).parents[1]), fmu=str(fmus[fmi]))
    for k in range(3):
        proc = run([sys.executable, "-c", script])
        assert proc.returncode == 0 and "clean end" in proc.stdout, (k, proc.stdout[-2000:] + proc.stderr[-2000:])


UNIMPLEMENTED = """
import sys
sys.path.insert(0, {tests!r})
from fmi_slave import Slave
s = Slave({fmu!r})
print("calling", flush=True)
s.fmu.getFloat32([1])
print("returned", flush=True)
"""


def test_the_boundary_an_fmi3_function_pythonfmu3_does_not_implement_ends_the_host(fmus):
    """The documented boundary (docs/FMU.md, Errors): pythonfmu3 throws a C++ exception out of the FMI 3
    functions it does not implement (here fmi3GetFloat32; the FMU has no Float32 variable), which aborts the
    host. If pythonfmu3 starts answering them, this test fails and the docs must change."""
    script = UNIMPLEMENTED.format(tests=str(Path(__file__).parents[1]), fmu=str(fmus[3]))
    proc = run([sys.executable, "-c", script])
    assert "calling" in proc.stdout and "returned" not in proc.stdout, proc.stdout + proc.stderr
    assert proc.returncode == -6 and "fmi3GetFloat32 not implemented" in proc.stderr, (proc.returncode, proc.stderr)
