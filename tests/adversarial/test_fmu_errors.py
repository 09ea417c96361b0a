"""The finger FMU's error handling, through fmpy's low-level API, FMI 2.0 and 3.0: bad inputs and
parameters, failed and refused steps, steps after an error. Nothing may be fatal or crash the host.

What pythonfmu / pythonfmu3 allow a Python slave: setters, getters and mode changes return OK (a refused
value is logged with status error); doStep returns OK or Discard (FMI 2) and any status (FMI 3). fmpy
raises FMICallException for a status above warning."""

import math

import pytest
from fmi_slave import DISCARD, ERROR, OK, VERSIONS, WARNING, Slave, packed_params, repack

FAILED_STEP = {2: DISCARD, 3: ERROR}
"""The status of a doStep that did not complete: pythonfmu's FMI 2 doStep knows only OK and Discard."""


@pytest.fixture(params=VERSIONS)
def slave(request, fmus):
    s = Slave(fmus[request.param], log=True, initialize=False)
    s.fmi = request.param
    yield s
    s.close()


def errors(messages):
    return [m for status, m in messages if status == ERROR]


def test_nan_input_is_refused_and_the_next_step_too(slave):
    slave.init({"drive": "force"})
    assert slave.step(0.0, 1e-3) == OK
    slave.messages()
    slave.set({"force_FDS": 0.5})
    slave.set({"force_FDS": math.nan})
    (message,) = errors(slave.messages())
    assert "force_FDS" in message and "nan" in message
    assert slave.value("force_FDS") == 0.5  # refused: the previous value stays
    assert slave.step(1e-3, 1e-3) == FAILED_STEP[slave.fmi]
    (message,) = errors(slave.messages())
    assert "doStep refused" in message and "force_FDS" in message
    assert slave.step(1e-3, 1e-3) == FAILED_STEP[slave.fmi]  # still refused
    slave.messages()
    slave.set({"force_FDS": 0.5})  # a finite value ends the refusal; nothing was computed meanwhile
    assert slave.step(1e-3, 1e-3) == OK
    assert not errors(slave.messages())


def test_infinite_shortening_input_is_refused(slave):
    slave.init()
    slave.set({"shortening_FDP": math.inf})
    assert "shortening_FDP" in errors(slave.messages())[0]
    assert slave.step(0.0, 1e-3) == FAILED_STEP[slave.fmi]
    slave.set({"shortening_FDP": 0.0})
    assert slave.step(0.0, 1e-3) == OK


def test_negative_force_warns_once_and_acts_as_zero(slave):
    slave.init({"drive": "force"})
    slave.set({"force_FDS": -1.0})
    (warning,) = slave.messages()
    assert warning[0] == WARNING and "force_FDS" in warning[1] and "0 N" in warning[1]
    slave.set({"force_FDS": -2.0})  # still negative: no new warning
    assert slave.messages() == []
    for k in range(5):
        assert slave.step(k * 1e-3, 1e-3) == OK
    assert slave.value("force_FDS") == -2.0
    assert slave.value("tension_FDS") <= 1e-6  # a rope cannot push
    assert slave.messages() == []


def test_out_of_range_parameters_at_initialization_are_refused(slave):
    slave.set(
        {"initial.PIP_deg": 500.0, "simulation.step": -1.0, "rope.axial_stiffness": math.nan, "drive": "50%s%d"}
    )  # a printf directive in a message must not reach the FMI 2 logger as one
    found = errors(slave.messages())
    assert len(found) == 4
    assert "initial.PIP_deg = 500.0" in found[0] and "simulation.step = -1.0" in found[1]
    assert "rope.axial_stiffness" in found[2] and "'50%s%d'" in found[3]
    slave.init()
    assert slave.value("initial.PIP_deg") == pytest.approx(math.degrees(slave.value("theta_PIP")))  # the packed value
    assert slave.step(0.0, 1e-3) == OK
    slave.set({"initial.PIP_deg": 30.0})  # fixed after initialization
    assert "fixed parameter" in errors(slave.messages())[0]


def test_a_refused_communication_point_changes_nothing(slave):
    slave.init()
    assert slave.step(0.5, 1e-3) == FAILED_STEP[slave.fmi]
    assert "finger is at t = 0.0" in errors(slave.messages())[0]
    assert slave.step(0.0, -1e-3) == FAILED_STEP[slave.fmi]
    assert slave.step(0.0, math.nan) == FAILED_STEP[slave.fmi]
    assert slave.step(0.0, 1e-3) == OK


def test_a_failed_step_is_reported_and_every_later_step_refused(slave):
    slave.init()
    assert slave.step(0.0, 1e-3) == OK
    saved = slave.get_state()
    theta = slave.value("theta_PIP")
    slave.messages()
    slave.set({"shortening_FDS": 0.2})  # 20 cm in 1 ms: a posture the sheaves cannot wrap
    assert slave.step(1e-3, 1e-3) == FAILED_STEP[slave.fmi]
    (message,) = errors(slave.messages())
    assert "the step from t = 0.001 s by 0.001 s failed" in message
    slave.set({"shortening_FDS": 0.0})
    for t in (1e-3, 2e-3):
        assert slave.step(t, 1e-3) == FAILED_STEP[slave.fmi]
        assert "error state" in errors(slave.messages())[0]
    assert math.isfinite(slave.value("theta_PIP"))  # outputs stay readable
    slave.set_state(saved)  # a state saved before the failure ends the error state
    assert slave.value("theta_PIP") == theta
    assert slave.step(1e-3, 1e-3) == OK
    assert not errors(slave.messages())


def test_a_communication_step_too_large_for_the_model_is_an_error(slave):
    slave.init()
    assert slave.step(0.0, 10.0) == FAILED_STEP[slave.fmi]
    (message,) = errors(slave.messages())
    assert "by 10.0 s failed" in message and "solver did not converge" in message
    assert slave.step(0.0, 1e-3) == FAILED_STEP[slave.fmi]  # no step from the state the failure left
    assert slave.step(10.0, 1e-3) == FAILED_STEP[slave.fmi]
    assert "error state" in errors(slave.messages())[-1]
    slave.fmu.reset()  # a reset ends the error state too
    slave.init()
    assert slave.step(0.0, 1e-3) == OK


# ----------------------------------------------------------------------------------------------
# FMUs packed by another exufinger


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_fmu_whose_variables_differ_refuses_to_step(fmus, tmp_path, fmi):
    other = repack(
        fmus[fmi],
        tmp_path / "other.fmu",
        edit_description=lambda xml: xml.replace('name="passive.MCP.scale"', 'name="passive.MCP.gain"'),
    )
    s = Slave(other, log=True, initialize=False)
    s.init()
    (message,) = errors(s.messages())
    assert "built by exufinger with other variables" in message and "passive.MCP.gain" in message
    assert s.step(0.0, 1e-3) == FAILED_STEP[fmi]
    assert "rebuild it" in errors(s.messages())[0]
    s.close()


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_fmu_built_before_the_step_control_keys_runs_as_it_did(fmus, tmp_path, fmi):
    """An FMU packed before simulation.step_control, step_tolerance, newton_tolerance, rope_model and the
    joint_limits table existed: its description lacks them (they are the last value references) and its
    parameter file too. It keeps its value references and runs with fixed steps, Newton tolerance 1e-8, the
    reeving ropes and no joint-range limits, as it was built."""
    import numpy as np

    import exufinger as ef
    from exufinger.cosim.variables import variable_registry
    from exufinger.params import ADDED_LATER

    registry = variable_registry()
    later = {n for n, i in registry.items() if i >= registry["simulation.step_control"]}  # registered since then

    def drop_variables(xml):
        from xml.etree import ElementTree

        root = ElementTree.fromstring(xml)
        variables = root.find("ModelVariables")
        dropped = [v for v in variables if v.get("name") in later]
        gone = {v.get("valueReference") for v in dropped}
        for v in dropped:
            variables.remove(v)  # the last ones: the FMI 2 ModelStructure indices of the others stay right
        kept = len(variables)
        structure = root.find("ModelStructure")
        # the structure's entries of the dropped outputs: by index (FMI 2) or value reference (FMI 3)
        for section in [structure] + list(structure if structure is not None else []):
            for u in [u for u in (section if section is not None else []) if len(u) == 0 or u.tag == "Unknown"]:
                if int(u.get("index", 0)) > kept or u.get("valueReference") in gone:
                    section.remove(u)
        return ElementTree.tostring(root, encoding="unicode")

    def drop_keys(toml):
        import tomllib

        import tomli_w

        data = tomllib.loads(toml)
        for key in ADDED_LATER:
            *tables, name = key.split(".")
            found = [data]
            for t in tables:  # '*': every tendon
                found = [f[k] for f in found for k in (f if t == "*" else [t])]
            for table in found:
                del table[name]
        return tomli_w.dumps(data)

    old = repack(fmus[fmi], tmp_path / "old.fmu", drop_variables, drop_keys)
    s = Slave(old, log=True)
    assert not later & set(s.vars)
    rows = s.advance(100)
    assert not errors(s.messages())
    s.close()
    old_keys = {k: v for k, v in ADDED_LATER.items() if k.startswith("simulation.")}  # the model as it was
    packed = ef.with_overrides(ef.default_params(), {**old_keys, "simulation.user_functions": "symbolic"})
    assert packed_params(old).simulation == packed.simulation
    assert packed_params(old).joint_limits.enabled is False
    model = ef.build_model(packed)
    stepper = ef.Stepper(model)
    for k in range(1, 101):
        stepper.advance(k * 1e-3)
    stepper.finalize()
    assert np.abs(np.degrees(rows[-1, :3] - model.joint_state()[0])).max() < 1e-9


# ----------------------------------------------------------------------------------------------
# an FMU that does not fit the host's exufinger, or whose packed files are damaged


def with_builder_version(version):
    def edit(rec):
        rec["exufinger"] = version
        return rec

    return edit


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_fmu_from_a_newer_exufinger_explains_and_refuses_to_step(fmus, tmp_path, fmi):
    import exufinger as ef

    newer = repack(fmus[fmi], tmp_path / "newer.fmu", edit_record=with_builder_version("99.0.0"))
    s = Slave(newer, log=True)
    message = errors(s.messages())[0]  # at instantiation (and again when initialization ends)
    assert "built by exufinger 99.0.0" in message and f"has exufinger {ef.__version__}" in message
    assert s.step(0.0, 1e-3) == FAILED_STEP[fmi]
    assert "doStep refused" in errors(s.messages())[0]
    assert math.isnan(s.value("theta_PIP"))  # nothing was built from parameters it cannot trust
    s.close()


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_fmu_from_an_older_exufinger_warns_and_runs(fmus, tmp_path, fmi):
    older = repack(fmus[fmi], tmp_path / "older.fmu", edit_record=with_builder_version("0.0.1"))
    s, plain = Slave(older, log=True), Slave(fmus[fmi])
    warnings = [m for status, m in s.messages() if status == WARNING]
    assert len(warnings) == 1 and "built by exufinger 0.0.1" in warnings[0]
    assert (s.advance(20) == plain.advance(20)).all()
    assert not errors(s.messages())
    s.close()
    plain.close()


@pytest.mark.parametrize("damage", ["garbage", "not a parameter set", "missing"])
@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_fmu_with_damaged_packed_parameters_explains_and_refuses_to_step(fmus, tmp_path, fmi, damage):
    from exufinger.cosim.tools import PARAMS_RESOURCE

    edits = {
        "garbage": {"edit_params": lambda text: text[: len(text) // 2] + "\n[[[ \x01"},
        "not a parameter set": {"edit_params": lambda text: "speed = 'fast'\n"},
        "missing": {"drop": [f"resources/{PARAMS_RESOURCE}"]},
    }
    damaged = repack(fmus[fmi], tmp_path / "damaged.fmu", **edits[damage])
    s = Slave(damaged, log=True)
    message = errors(s.messages())[0]
    assert f"packed parameters (resources/{PARAMS_RESOURCE}) cannot be used" in message and "rebuild" in message
    assert s.step(0.0, 1e-3) == FAILED_STEP[fmi]
    assert math.isnan(s.value("theta_PIP"))
    s.close()


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_fmu_with_the_start_up_script_of_9dfa6d5_still_runs(fmus, tmp_path, fmi):
    """An FMU built before the start-up module (commit 9dfa6d5: its script defines the slave class itself and
    has no host record) runs with this exufinger exactly like a new one, in a Python host. It runs in a
    process of its own: pythonfmu 0.7 would release a reference to the FMI 2 script module's namespace for it
    that only the new script holds (see fmu/exufinger_finger_fmi2.py)."""
    import json
    import subprocess
    import sys
    import zipfile
    from pathlib import Path

    from fmpy import simulate_fmu

    from exufinger.cosim.tools import HOST_RECORD, STARTUP

    script = f"exufinger_finger_fmi{fmi}.py"
    old_script = (Path(__file__).parents[1] / "data" / "fmu_scripts_9dfa6d5" / script).read_bytes()
    old = tmp_path / "old-script.fmu"
    with zipfile.ZipFile(fmus[fmi]) as zin, zipfile.ZipFile(old, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if item.filename in (f"resources/{HOST_RECORD}", f"resources/{STARTUP}"):
                continue
            zout.writestr(item, old_script if item.filename == f"resources/{script}" else zin.read(item.filename))
    run = (
        "import json, sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], stop_time=0.03, output_interval=1e-3); "
        "print(json.dumps(r['theta_PIP'].tolist()))"
    )
    proc = subprocess.run([sys.executable, "-c", run, str(old)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    new = simulate_fmu(str(fmus[fmi]), stop_time=0.03, output_interval=1e-3)
    assert json.loads(proc.stdout.splitlines()[-1]) == new["theta_PIP"].tolist()


@pytest.mark.parametrize(
    "built, running, expected",
    [
        ("0.2.0", "0.2.0", None),
        (None, "0.2.0", None),
        ("0.1.0", "0.2.0", "warning"),
        ("0.1.0", "0.2.0.dev1", "warning"),
        ("1.0", "1.0.0", "warning"),
        ("0.2.0rc1", "0.2.0", "warning"),
        ("0.2.0", "0.2.0rc1", "warning"),
        ("0.3.0", "0.2.0", "fatal"),
        ("1.0.1", "1.0", "fatal"),
        ("nightly", "0.2.0", "fatal"),
    ],
)
def test_version_note_for_an_fmu_from_another_exufinger(built, running, expected):
    from exufinger.fmu.core_calls import version_note

    message, fatal = version_note(built, running)
    assert (None if message is None else "fatal" if fatal else "warning") == expected, message
    if message:
        assert built in message and running in message
