"""The finger FMU (FMI 2.0 and 3.0): validation, fmpy against the library, force drive, state, several
instances and reset, the ecos co-simulation engine (Python API and command line), the closed-loop SSP."""

import math
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from fmi_slave import DT, VERSIONS, Slave, packed_params, repack
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu
from helpers import PAPER_TENDONS, angles_deg, assert_documented, sci
from hosts import ecos_executable, read_ecos_csv, run_ecos

import exufinger as ef
from exufinger.cli.app import main
from exufinger.cosim.tools import check_fmu
from exufinger.cosim.variables import FMU_NUMERICS, fmu_default_params, fmu_variables
from exufinger.params import to_toml

ROOT = Path(__file__).resolve().parents[1]
NO_RAMP = {"tendon.FDS.speed": 0.0, "tendon.FDP.speed": 0.0}


@pytest.fixture(scope="session")
def fig6(reference_cache):
    """The library's Fig. 6 run on the reference numerics, which the FMU's accuracy is stated against."""
    return reference_cache("fig6-passive")


def fmpy_angles_deg(result, names=("theta_MCP", "theta_PIP", "theta_DIP")):
    """Joint angles [deg] of an fmpy result (radians), one row per sample."""
    return np.degrees(np.column_stack([result[n] for n in names]))


def ramp_input(lib):
    """The Fig. 6 shortening ramp sampled every communication step, as fmpy input signals."""
    t = np.arange(round(lib.t_stop / DT) + 2) * DT
    names = ["shortening_FDS", "shortening_FDP", "force_FDS", "force_FDP"]
    sig = np.zeros(len(t), dtype=[("time", float)] + [(n, float) for n in names])
    sig["time"] = t
    for tn in PAPER_TENDONS:
        sig[f"shortening_{tn}"] = lib.params.tendon.get(tn).speed * t
    return sig


# ----------------------------------------------------------------------------------------------
# building and checking


@pytest.mark.parametrize("fmi", VERSIONS)
def test_fmpy_validate_finds_no_problem(fmus, fmi):
    assert validate_fmu(str(fmus[fmi])) == []
    md = read_model_description(str(fmus[fmi]))
    assert md.fmiVersion.startswith(str(fmi))
    cs = md.coSimulation
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and cs.canHandleVariableCommunicationStepSize
    for v in md.modelVariables:
        assert v.description, v.name
        if v.type in ("Real", "Float64") and v.causality != "independent":
            assert v.unit, v.name
    assert {v.name for v in md.modelVariables} >= {v.name for v in fmu_variables()}
    assert float(md.defaultExperiment.stepSize) == pytest.approx(ef.default_params().simulation.output_interval)
    assert float(md.defaultExperiment.stopTime) == pytest.approx(ef.default_params().simulation.t_end)


@pytest.mark.parametrize("fmi", VERSIONS)
def test_fmu_check_command_passes_a_good_fmu(fmus, fmi, capsys):
    assert main(["fmu", "check", str(fmus[fmi])]) == 0
    assert "ok" in capsys.readouterr().out


def test_fmu_check_command_fails_on_problems(fmus, tmp_path, capsys):
    broken = repack(
        fmus[2],
        tmp_path / "broken.fmu",
        edit_description=lambda xml: re.sub(r"<UnitDefinitions>.*?</UnitDefinitions>", "", xml, flags=re.S),
    )
    assert check_fmu(broken) and all("fmpy validate" in p for p in check_fmu(broken))
    assert main(["fmu", "check", str(broken)]) == 1
    assert "is not defined" in capsys.readouterr().out
    assert main(["fmu", "check", str(tmp_path / "missing.fmu")]) == 2
    # files that are no FMU at all: one line, exit 2, no traceback
    (tmp_path / "text.fmu").write_text("not an FMU")
    (tmp_path / "empty.fmu").write_bytes(b"")
    (tmp_path / "truncated.fmu").write_bytes(fmus[2].read_bytes()[:3000])
    capsys.readouterr()
    for name in ("text", "empty", "truncated"):
        assert main(["fmu", "check", str(tmp_path / f"{name}.fmu")]) == 2
        assert capsys.readouterr().err == f"exufinger: error: {tmp_path / name}.fmu: not an FMU (not a zip archive)\n"
        assert check_fmu(tmp_path / f"{name}.fmu") == ["not an FMU (not a zip archive)"]


def test_fmu_build_into_a_directory_named_like_an_fmu_says_where_it_wrote(tmp_path, capsys):
    (tmp_path / "d.fmu").mkdir()
    assert main(["fmu", "build", "--out", str(tmp_path / "d.fmu")]) == 0
    assert capsys.readouterr().out.startswith(f"wrote {tmp_path / 'd.fmu' / 'ExufingerFingerFMI2.fmu'} ")


def test_fmu_build_replaces_an_fmu_whole_or_not_at_all(fmus, tmp_path, monkeypatch):
    """A build that fails while writing (a full disk) leaves the FMU that was there, and no temporary file."""
    from exufinger.cosim import tools as fmu_tools

    target = tmp_path / "finger.fmu"
    target.write_bytes(fmus[2].read_bytes())
    before = target.read_bytes()

    def full_disk(src, dst, length=0):
        dst.write(src.read(1000))
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(fmu_tools.shutil, "copyfileobj", full_disk)
    with pytest.raises(OSError, match="No space left"):
        fmu_tools.build_fmu(target, fmi=2)
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["finger.fmu"]


def test_fmu_host_command_prints_what_a_cxx_master_needs(fmus, tmp_path, capsys):
    import json
    import sysconfig
    import zipfile

    record = json.loads(zipfile.ZipFile(fmus[2]).read("resources/exufinger_host.json"))
    if record["libpython"] is None:
        pytest.skip("this Python has no shared libpython")
    assert main(["fmu", "host", str(fmus[2])]) == 0
    libdir = Path(sysconfig.get_config_var("LIBDIR"))
    assert Path(record["libpython"]).parent == libdir and Path(record["libpython"]).name.startswith("libpython")
    assert capsys.readouterr().out == f"LD_PRELOAD={record['libpython']}\nPYTHONHOME={sys.base_prefix}\n"
    assert main(["fmu", "host", str(fmus[3]), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["record"]["exufinger"] == ef.__version__ and out["record"]["prefix"] == sys.prefix
    (tmp_path / "text.fmu").write_text("not a zip")
    assert main(["fmu", "host", str(tmp_path / "text.fmu")]) == 2
    assert "not an exufinger FMU with a build record" in capsys.readouterr().err


def test_fmu_build_command_packs_the_chosen_parameters(tmp_path, capsys):
    out = tmp_path / "custom.fmu"
    assert main(["fmu", "build", "--fmi", "3", "--out", str(out), "--set", "initial.PIP_deg=20"]) == 0
    assert str(out) in capsys.readouterr().out
    md = read_model_description(str(out))
    start = {v.name: v.start for v in md.modelVariables}
    assert float(start["initial.PIP_deg"]) == 20.0
    # the packed file is a complete parameter set of the model; without --params: the packaged defaults
    # with the FMU's numerics, then --set
    assert packed_params(out) == ef.with_overrides(fmu_default_params(), {"initial.PIP_deg": 20.0})
    assert fmu_default_params() == ef.with_overrides(ef.default_params(), FMU_NUMERICS)
    # with --params: that file as it is
    (tmp_path / "lib.toml").write_text(to_toml(ef.default_params()))
    assert main(["fmu", "build", "--out", str(tmp_path / "lib.fmu"), "--params", str(tmp_path / "lib.toml")]) == 0
    assert packed_params(tmp_path / "lib.fmu") == ef.default_params()


# ----------------------------------------------------------------------------------------------
# fmpy against the library


@pytest.mark.parametrize("fmi", VERSIONS)
def test_fig6_ramp_input_matches_the_reference_run(fmus, fig6, fmi):
    r = simulate_fmu(
        str(fmus[fmi]),
        stop_time=fig6.t_stop,
        output_interval=DT,
        input=ramp_input(fig6),
        start_values={**NO_RAMP, "stop_at_angle": False},
    )
    np.testing.assert_allclose(r["time"], fig6.time, atol=1e-12)
    deviation = np.abs(fmpy_angles_deg(r) - angles_deg(fig6))
    assert deviation.max() < 0.2, deviation.max()
    assert math.degrees(r["theta_PIP"][-1] - r["theta_PIP"][0]) > 30  # the whole Fig. 6 flexion
    worst_sample, worst_joint = np.unravel_index(deviation.argmax(), deviation.shape)
    after = {t: deviation[r["time"] >= t - 1e-9].max() for t in (0.02, 0.1, 0.3)}
    assert_documented(
        "FMU.md",
        f"by at most {deviation.max():.3f} deg ({ef.JOINTS[worst_joint]}, at {r['time'][worst_sample] * 1e3:.0f} ms;",
        f"from 20 ms on at most {after[0.02]:.3f} deg, from 0.1 s on {after[0.1]:.3f} deg, from 0.3 s on "
        f"{sci(after[0.3], 2)} deg, and {sci(deviation[-1].max(), 2)} deg at the stop",
    )


@pytest.mark.parametrize("fmi", VERSIONS)
def test_default_experiment_is_fig6_and_ends_at_its_stop_rule(fmus, fig6, fmi):
    r = simulate_fmu(str(fmus[fmi]), output_interval=DT)
    time, first = np.unique(r["time"], return_index=True)  # FMI 2: fmpy samples the last point twice
    np.testing.assert_allclose(time, fig6.time, atol=1e-12)
    deviation = np.abs(fmpy_angles_deg(r[first]) - angles_deg(fig6)).max()
    assert deviation < 0.2
    assert_documented(
        "FMU.md",
        f"matches the reference run to {sci(deviation, 3)} deg",
        f"ends on the same sample ({fig6.t_stop:.3f} s)",
    )


def library_force_run(params, forces, n):
    """Joint angles [deg] after n output intervals of the library's force drive (``Stepper`` chunks)."""
    model = ef.build_model(params, drive="force")
    model.drive.force.update(forces)
    stepper = ef.Stepper(model)
    for k in range(1, n + 1):  # in chunks of the output interval, as the library's runs step
        stepper.advance(k * DT)
    stepper.finalize()
    return np.degrees(model.joint_state()[0])


def test_force_drive_reaches_the_posture_of_the_library_force_run(fmus):
    forces = {"FDS": 0.8, "FDP": 0.6}
    n = 800
    same_numerics = library_force_run(fmu_default_params(), forces, n)
    library = library_force_run(ef.with_numerics(ef.default_params(), "reference"), forces, n)
    slave = Slave(fmus[2], start={"drive": "force"})
    slave.set({f"force_{t}": f for t, f in forces.items()})
    rows = slave.advance(n)
    slave.close()
    assert np.abs(np.degrees(rows[-1, :3]) - same_numerics).max() < 1e-6
    # the FMU's numerics (adaptive steps, symbolic, Newton 1e-5, moment-arm ropes) against the reference ones
    apart = np.abs(np.degrees(rows[-1, :3]) - library).max()
    assert apart < 1e-4
    assert_documented("FMU.md", f"within {sci(apart, 2)} deg of one with the reference numerics")
    assert library[1] - ef.default_params().initial.PIP_deg > 10
    np.testing.assert_allclose(rows[-1, 3:], [forces["FDS"], forces["FDP"]], rtol=1e-2)


# ----------------------------------------------------------------------------------------------
# state, instances, reset


@pytest.mark.parametrize("fmi", VERSIONS)
def test_saved_and_restored_state_reproduces_the_trajectory(fmus, fmi):
    slave = Slave(fmus[fmi])
    slave.advance(150)
    state, t_saved = slave.get_state(), slave.t
    first = slave.advance(80)
    slave.set_state(state)
    slave.t = t_saved
    again = slave.advance(80)
    np.testing.assert_array_equal(again, first)
    data = slave.serialize(state)
    slave.set_state(slave.deserialize(data))
    slave.t = t_saved
    np.testing.assert_array_equal(slave.advance(80), first)
    assert np.degrees(first[-1, 1] - first[0, 1]) > 1
    slave.close()


def test_two_instances_and_both_versions_in_one_process(fmus):
    solo = Slave(fmus[2], "solo")
    expected = solo.advance(60)
    solo.close()
    a, b, c = Slave(fmus[2], "a"), Slave(fmus[2], "b", start={"tendon.FDP.speed": 0.0}), Slave(fmus[3], "c")
    rows = {"a": [], "b": [], "c": []}
    for _ in range(60):
        for name, s in (("a", a), ("b", b), ("c", c)):
            rows[name].append(s.advance()[0])
    np.testing.assert_array_equal(np.array(rows["a"]), expected)
    np.testing.assert_array_equal(np.array(rows["c"]), expected)
    assert np.abs(np.array(rows["b"]) - expected).max() > 1e-3  # b's FDP stayed slack: it really is separate
    for s in (a, b, c):
        s.close()


@pytest.mark.parametrize("fmi", VERSIONS)
def test_reset_starts_over(fmus, fmi):
    slave = Slave(fmus[fmi])
    first = slave.advance(40)
    slave.reset()
    np.testing.assert_array_equal(slave.advance(40), first)
    slave.reset(start={"initial.PIP_deg": 20.0})
    assert slave.get(["theta_PIP"])[0] == pytest.approx(math.radians(20.0))
    slave.close()


@pytest.mark.parametrize("fmi", VERSIONS)
def test_refused_parameter_values_leave_the_fmu_running(fmus, fmi):
    # out of range before initialization, and a fixed parameter after it: refused (logged), not fatal
    slave = Slave(fmus[fmi], start={"initial.PIP_deg": 500.0})
    default = ef.default_params().initial.PIP_deg
    assert slave.get(["initial.PIP_deg"])[0] == default
    slave.set({"initial.PIP_deg": 30.0})
    assert slave.get(["initial.PIP_deg"])[0] == default
    slave.set({"tendon.FDS.speed": 0.0})  # tunable: accepted
    assert slave.get(["tendon.FDS.speed"])[0] == 0.0
    assert np.degrees(slave.advance(5)[-1, 1]) == pytest.approx(default, abs=2.0)
    slave.close()


# ----------------------------------------------------------------------------------------------
# ecos, an independent C++ master (imported in the tests: its library loads libtbb at import)


def fmpy_reference(path, stop_time):
    return simulate_fmu(str(path), stop_time=stop_time, output_interval=DT, start_values={"stop_at_angle": False})


@pytest.mark.parametrize("fmi", VERSIONS)
def test_ecos_python_api_gives_the_fmpy_result(fmus, fmi):
    import ecospy

    stop = 0.3
    ref = fmpy_reference(fmus[fmi], stop)
    structure = ecospy.EcosSimulationStructure()
    structure.add_model("finger", str(fmus[fmi]))
    structure.add_parameter_set("run", {"finger::stop_at_angle": False})
    rows = []
    with ecospy.EcosSimulation(structure=structure, step_size=DT) as sim:
        sim.init(parameter_set="run")
        for _ in range(round(stop / DT)):
            rows.append([sim.step()] + [sim.get_real(f"finger::theta_{j}") for j in ef.JOINTS])
        sim.terminate()
    rows = np.array(rows)
    np.testing.assert_allclose(rows[:, 0], ref["time"][1:], atol=1e-12)
    # the masters' communication times differ by rounding (ecos accumulates t += dt, up to 1e-12 s); the stiff,
    # heavily damped rope (DA/EA = 3 ms) amplifies that to about 2e-9 deg
    assert np.abs(np.degrees(rows[:, 1:]) - fmpy_angles_deg(ref)[1:]).max() < 1e-7


@pytest.mark.parametrize("fmi", VERSIONS)
def test_ecos_command_line_gives_the_fmpy_result(fmus, tmp_path, fmi):
    # the C++ host gets only what `exufinger fmu host` prints (docs/FMU.md): libpython preloaded, PYTHONHOME
    stop = 0.3
    proc = run_ecos(ecos_executable(tmp_path), fmus[fmi], tmp_path, stop)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    data = read_ecos_csv(tmp_path / f"{fmus[fmi].stem}.csv")
    ref = fmpy_reference(fmus[fmi], stop)
    n = len(data)
    assert n >= round(stop / DT) - 1
    np.testing.assert_allclose(data[:, 0], ref["time"][:n], atol=1e-9)
    # the CSV holds 6 decimals of rad
    assert np.abs(data[:, 1:] - np.column_stack([ref[f"theta_{j}"][:n] for j in ef.JOINTS])).max() < 1e-6


# ----------------------------------------------------------------------------------------------
# closed loop and documentation


@pytest.mark.slow
def test_closed_loop_ssp_reaches_the_target_in_fmpy_and_ecos(tmp_path):
    sys.path.insert(0, str(ROOT / "examples" / "closed_loop"))
    try:
        import closed_loop
    finally:
        sys.path.pop(0)
    summary = closed_loop.run(tmp_path)
    assert validate_fmu(str(tmp_path / "controller.fmu")) == []
    target = summary["target_deg"]
    for master, final in summary["final_PIP_deg"].items():
        assert abs(final - target) < 0.5, (master, final)
        r = summary["results"][master]
        assert np.degrees(r["theta_PIP"][0]) < target - 30  # it started far away
        assert np.degrees(r["theta_PIP"].max()) < target + 2  # and did not overshoot much
    assert abs(summary["final_PIP_deg"]["fmpy"] - summary["final_PIP_deg"]["ecos"]) < 0.2
    fmpy, ecos = (summary["results"][m] for m in ("fmpy", "ecos"))
    np.testing.assert_allclose(fmpy["time"], ecos["time"], atol=1e-9)
    t, apart = fmpy["time"], np.degrees(np.abs(fmpy["theta_PIP"] - ecos["theta_PIP"]))
    at_5ms = int(np.argmin(np.abs(t - 5e-3)))
    close = t[np.flatnonzero(apart >= 1.0)[-1] + 1]  # from here on they stay within 1 deg
    assert_documented(
        "FMU.md",
        f"final PIP {summary['final_PIP_deg']['fmpy']:.2f} deg in fmpy.ssp and "
        f"{summary['final_PIP_deg']['ecos']:.2f} deg in ecos",
        f"the fmpy.ssp finger is at {np.degrees(fmpy['theta_PIP'][at_5ms]):.1f} deg PIP after 5 ms, the ecos one at "
        f"{np.degrees(ecos['theta_PIP'][at_5ms]):.1f} deg",
        f"differ by up to {apart.max():.1f} deg around {t[apart.argmax()] * 1e3:.0f} ms, by less than 1 deg from "
        f"{close:.2f} s on, and by {apart[-1]:.2f} deg at the end",
    )


def _example(name):
    sys.path.insert(0, str(ROOT / "examples" / "closed_loop"))
    try:
        return __import__(name)
    finally:
        sys.path.pop(0)


def test_the_fes_loop_tracks_the_pip_trajectory_in_fmpy_and_ecos(tmp_path):
    fes_loop = _example("fes_loop")
    summary = fes_loop.run(tmp_path)
    assert validate_fmu(str(tmp_path / "controller.fmu")) == [] and summary["figure"].is_file()
    for master, errors in summary["tracking"].items():
        assert errors["rms_deg"] < 1.5 and errors["max_deg"] < 5.0, (master, errors)
        assert errors["settled_max_deg"] < 0.05, (master, errors)  # the integral removes the offset
        lo, hi = errors["excitation_range"]
        assert 0.0 <= lo and hi <= 1.0
        assert_documented(
            "FMU.md",
            f"RMS tracking error {errors['rms_deg']:.2f} deg, largest {errors['max_deg']:.2f} deg (while moving), "
            f"at most {math.ceil(errors['settled_max_deg'] * 1e3) / 1e3:.3f} deg once settled",
            f"({lo:.2g} to {hi:.2g} in this run)",
        )
    fmpy, ecos = (summary["results"][m] for m in ("fmpy", "ecos"))
    assert np.abs(fmpy["theta_PIP"] - ecos["theta_PIP"]).max() < 1e-9  # the same steps in both masters


def test_the_fes_controller_saturates_and_does_not_wind_up():
    controller = _example("exufinger_fes_controller").ExufingerFesController(instance_name="c", resources=None)
    controller.start_s, controller.move_s = 0.0, 1e-3
    controller.target1_deg = controller.target2_deg = 90.0
    controller.angle = 0.0
    for k in range(2000):  # a plant that never moves: the command saturates at 1 and stays there
        controller.do_step(k * 1e-3, 1e-3)
    assert controller.excitation_FDS == 1.0 and controller.excitation_FDP == 1.0
    stuck = controller._integral
    assert stuck * controller.ki < 1.0 + controller.kp * np.radians(90.0)  # stopped integrating at saturation
    controller.angle = np.radians(95.0)  # past the target: the excitation drops at once, not after unwinding
    controller.do_step(2.0, 1e-3)
    assert controller.excitation_FDS < 1.0
    controller.target1_deg = controller.target2_deg = 0.0
    for k in range(500):  # the integral unwinds until the command reaches 0 ...
        controller.do_step(2.001 + k * 1e-3, 1e-3)
    at_zero = controller._integral
    for k in range(500):  # ... and stops there while the command would go below 0
        controller.do_step(2.501 + k * 1e-3, 1e-3)
    assert controller.excitation_FDS == 0.0 and controller._integral == pytest.approx(at_zero, abs=2e-3)
    assert abs(controller.kp * (0.0 - controller.angle) + controller.ki * at_zero) < 0.01


def test_docs_list_every_variable():
    text = (ROOT / "docs" / "FMU.md").read_text()
    rows = set(re.findall(r"^\| [^|]* \| `([^`]+)` \|", text, flags=re.M))
    assert rows == {v.name for v in fmu_variables()} | {"time"}


@pytest.mark.parametrize("fmi", VERSIONS)
def test_one_call_for_many_variables_answers_as_one_call_each(fmus, fmi):
    """The slave answers a getReal / getFloat64 of many value references in one pass (outputs computed once);
    it gives what one call per variable gives, parameters and inputs included, and a list with one unknown
    value reference still answers the others (and the unknown one with NaN)."""
    s = Slave(fmus[fmi], log=True)
    s.set({"force_FDS": 0.5, "tendon.FDS.speed": 0.03})
    s.advance(20)
    names = [n for n, v in s.vars.items() if v.type in ("Real", "Float64") and n != "time"]
    together = s.get(names)
    one_by_one = np.array([s.value(n) for n in names])
    np.testing.assert_array_equal(together, one_by_one)
    assert together[names.index("tendon.FDS.speed")] == 0.03 and together[names.index("force_FDS")] == 0.5
    vrs = [s.vars["theta_PIP"].valueReference, 99999, s.vars["tension_FDP"].valueReference]
    mixed = s.fmu.getFloat64(vrs) if s.v3 else s.fmu.getReal(vrs)
    assert mixed[0] == s.value("theta_PIP") and math.isnan(mixed[1]) and mixed[2] == s.value("tension_FDP")
    assert any("no variable has value reference 99999" in m for _, m in s.messages())
    # the same value references again (their names are looked up once): the refusal is logged again, and
    # the outputs read after a step are that step's
    refused = sum("99999" in m for _, m in s.messages())
    mixed = s.fmu.getFloat64(vrs) if s.v3 else s.fmu.getReal(vrs)
    assert math.isnan(mixed[1]) and sum("99999" in m for _, m in s.messages()) == refused + 1
    outputs = [n for n in names if s.vars[n].causality == "output"]
    for _ in range(2):
        s.advance(1)
        np.testing.assert_array_equal(s.get(outputs), [s.value(n) for n in outputs])
    s.close()


def test_the_fmi3_time_variable_reads_the_time(fmus):
    """FMI 3's `time` (value reference 0) is the slave's own variable, not the instance's: read with the other
    Float64 variables it gives the time, and no error."""
    s = Slave(fmus[3], log=True)
    s.advance(10)
    vrs = [0, s.vars["theta_PIP"].valueReference]
    t, theta = s.fmu.getFloat64(vrs)
    assert t == pytest.approx(10 * DT) and theta == s.value("theta_PIP")
    assert not [m for status, m in s.messages() if status >= 3], s.messages()
    s.close()
