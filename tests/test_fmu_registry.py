"""The append-only FMU variable registry (exufinger/data/fmu_variables.txt): value references are fixed per
variable forever, so an FMU built earlier keeps working when variables are added."""

import zipfile
from pathlib import Path

import pytest
from fmi_slave import VERSIONS
from fmpy import read_model_description

from exufinger.cosim import variables as cosim
from exufinger.cosim.tools import packed_variable_problems

DATA = Path(__file__).parent / "data"
RELEASES = ("9dfa6d5", "ea348f3")
"""Commits whose FMU variables (``tests/data/fmu_variables_<commit>.txt``, in value-reference order) are kept:
9dfa6d5 (before the muscle variables) and ea348f3 (before the extensor's); the last is the previous release."""
PREVIOUS = DATA / f"fmu_variables_{RELEASES[-1]}.txt"


def names(path):
    return [line.strip() for line in path.read_text().splitlines() if line.strip() and not line.startswith("#")]


def test_the_registry_only_grew_since_the_previous_releases():
    registry = list(cosim.variable_registry())
    for commit in RELEASES:
        previous = names(DATA / f"fmu_variables_{commit}.txt")
        assert registry[: len(previous)] == previous, commit
    assert len(set(registry)) == len(registry)


def test_every_variable_is_registered_and_listed_in_registry_order():
    variables = [v.name for v in cosim.fmu_variables()]
    order = cosim.variable_registry()
    assert set(variables) <= set(order)
    assert variables == sorted(variables, key=order.get)


def test_built_fmus_use_the_registry_value_references(fmus):
    order = cosim.variable_registry()
    for fmi in VERSIONS:
        md = read_model_description(str(fmus[fmi]))
        offset = 1 if fmi == 3 else 0  # FMI 3: `time` comes first
        for v in md.modelVariables:
            if v.name != "time":
                assert v.valueReference == order[v.name] + offset, (fmi, v.name)


def test_a_new_output_does_not_break_an_fmu_built_before_it(fmus, tmp_path, monkeypatch):
    # the FMU of the fixture was built without it; this exufinger has one output more, appended to the registry
    registry = cosim.variable_registry()
    monkeypatch.setitem(cosim.OUTPUTS, "work_done", ("Real", "J", "rope work done on the finger"))
    monkeypatch.setattr(cosim, "variable_registry", lambda: {**registry, "work_done": len(registry)})
    for fmi in VERSIONS:
        offset = 1 if fmi == 3 else 0
        registered = {i + offset: v.name for i, v in enumerate(cosim.fmu_variables())} | ({0: "time"} if offset else {})
        assert "work_done" in registered.values()
        unzipped = tmp_path / f"fmi{fmi}"
        with zipfile.ZipFile(fmus[fmi]) as z:
            z.extractall(unzipped)
        assert packed_variable_problems(unzipped / "resources", registered) == []


def _previous_description(text: str, fmi: int) -> str:
    """A model description without the variables the previous release's registry lacked. They are the
    registry's last: their elements go, and the structure's references to them (FMI 2: 1-based positions in
    the variable list; FMI 3: value references)."""
    import re

    kept = set(names(PREVIOUS))
    offset = 1 if fmi == 3 else 0
    order = cosim.variable_registry()
    dropped = {order[n] + offset for n in order if n not in kept}
    count = len(kept) + offset

    def variable(m: re.Match) -> str:
        return m.group(0) if m.group(2) in kept or m.group(2) == "time" else ""

    def position(m: re.Match) -> str:
        return "" if int(m.group(1)) > count else m.group(0)

    def reference(m: re.Match) -> str:
        return "" if int(m.group(2)) in dropped else m.group(0)

    element = r"<(ScalarVariable|Float64|Boolean|String)\b[^>]*?name=\"([^\"]+)\"[^>]*?(/>|>.*?</\1>)"
    text = re.sub(element, variable, text, flags=re.S)
    text = re.sub(r'<Unknown index="(\d+)"[^>]*?/>', position, text)
    return re.sub(r'<(Output|InitialUnknown) valueReference="(\d+)"[^>]*?/>', reference, text)


def _as_built_by_the_previous_release(fmu: Path, out: Path, fmi: int) -> Path:
    """``fmu`` as the previous release built it: its model description without the variables that release's
    registry lacked (the extensor's), and its packed parameters without the tendon keys it had not
    (``side``, ``length_drive``)."""
    import tomllib

    import tomli_w

    from exufinger.cosim.tools import PARAMS_RESOURCE

    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "modelDescription.xml":
                data = _previous_description(data.decode(), fmi).encode()
            elif item.filename == f"resources/{PARAMS_RESOURCE}":
                params = tomllib.loads(data.decode())
                for tendon in params["tendon"].values():
                    del tendon["side"], tendon["length_drive"]
                data = tomli_w.dumps(params).encode()
            zout.writestr(item, data)
    return out


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_fmu_of_the_previous_release_runs_with_this_exufinger(fmus, tmp_path, fmi):
    """An FMU with the previous release's variables (before the extensor's) and packed parameters (before
    the tendon keys) passes fmpy's validation and runs with this exufinger exactly like a new one, in a
    process of its own (a crash fails the test, not the run)."""
    import json
    import subprocess
    import sys

    from fmpy import simulate_fmu
    from fmpy.validation import validate_fmu

    old = _as_built_by_the_previous_release(fmus[fmi], tmp_path / "previous.fmu", fmi)
    md = read_model_description(str(old))
    assert {v.name for v in md.modelVariables} - {"time"} == set(names(PREVIOUS))
    assert validate_fmu(str(old)) == []
    run = (
        "import json, sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.03, output_interval=1e-3); "
        "print(json.dumps([r['theta_PIP'].tolist(), r['tension_FDP'].tolist()]))"
    )
    proc = subprocess.run([sys.executable, "-c", run, str(old)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    new = simulate_fmu(str(fmus[fmi]), stop_time=0.03, output_interval=1e-3)
    assert json.loads(proc.stdout.splitlines()[-1]) == [new["theta_PIP"].tolist(), new["tension_FDP"].tolist()]
