"""The compatibility matrix of docs/FMU.md, beyond fmpy and ecos (tests/test_fmu.py, tests/test_fmu_hosts.py):
the Open Simulation Platform's libcosim (libcosimpy), fmu-manipulation-toolbox's checker and a container FMU of
the finger. Each runs the Fig. 6 start (0.3 s at 1 ms), matches fmpy within 1e-6 deg and exits cleanly; each
host runs in a process of its own with a short timeout."""

import json
import shutil
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from fmi_slave import VERSIONS
from hosts import STOP, host_without, run

import exufinger as ef

THETAS = [f"theta_{j}" for j in ef.JOINTS]

LIBCOSIM = """
    import json, sys
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave
    from libcosimpy._internal import get_last_error_message

    log_output_level(CosimLogLevel.WARNING)
    fmu, stop_at_angle, steps = sys.argv[1], sys.argv[2], int(sys.argv[3])
    execution = CosimExecution.from_step_size(step_size=1_000_000)  # ns
    slave = CosimLocalSlave(fmu_path=fmu, instance_name="finger")
    if not slave.ptr():  # libcosimpy passes a NULL slave on, which crashes in libcosim: check first
        print(json.dumps({"load_error": get_last_error_message()}))
        sys.exit(0)
    index = execution.add_local_slave(local_slave=slave)
    vr = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    if stop_at_angle != "-":
        execution.boolean_initial_value(index, vr["stop_at_angle"], stop_at_angle == "true")
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    rows, error = [], None
    for _ in range(steps):
        if not execution.step():
            error = get_last_error_message()
            break
        rows.append(observer.last_real_values(index, [vr[f"theta_{j}"] for j in ("MCP", "PIP", "DIP")]))
    execution.stop()
    print(json.dumps({"rows": rows, "error": error}))
    """


def libcosim(fmu, stop_at_angle="false", steps=None, python=sys.executable):
    """libcosim's run of ``fmu`` in a process of its own: {'rows': theta after each 1 ms step, 'error': ...} or
    {'load_error': ...}; ``steps`` of 1 ms (default: up to STOP)."""
    pytest.importorskip("libcosimpy")
    steps = round(STOP / 1e-3) if steps is None else steps
    proc = run([python, "-c", textwrap.dedent(LIBCOSIM), fmu, stop_at_angle, steps])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1]), proc


def thetas(result, rows=slice(None)):
    return np.column_stack([result[n][rows] for n in THETAS])


def test_libcosim_runs_the_fmi2_fmu_like_fmpy(fmus, reference):
    out, _ = libcosim(fmus[2])
    assert out["error"] is None and len(out["rows"]) == round(STOP / 1e-3)
    deviation = np.degrees(np.abs(np.array(out["rows"]) - thetas(reference[2], slice(1, None)))).max()
    assert deviation < 1e-6, deviation


def test_libcosim_ends_at_the_stop_request(fmus, reference):
    out, _ = libcosim(fmus[2], stop_at_angle="true", steps=1000)
    # libcosim reports the FMU's stop (FMI 2: Discard with terminated) as a failed step, at the stop posture
    assert out["error"] and 600 < len(out["rows"]) < 700
    assert np.degrees(max(out["rows"][-1])) == pytest.approx(ef.default_params().simulation.stop_angle_deg, abs=0.5)


def test_libcosim_cannot_load_fmi3_units_yet(fmus):
    """libcosim 0.11 (libcosimpy 0.0.6) reads FMI 1.0 and 2.0 only: it refuses any FMI 3 FMU before reading the
    rest of its description (so the finger's description is not at fault). When this fails, libcosim loads FMI 3:
    add it to the matrix."""
    out, _ = libcosim(fmus[3])
    assert "Unsupported FMI version" in out.get("load_error", ""), out


def test_libcosim_without_the_model_survives(fmus, tmp_path):
    python, _, fmu = host_without(tmp_path, fmus[2], "exufinger")
    out, proc = libcosim(fmu, steps=5, python=python)
    # the stand-in loads, its first step is refused, and libcosim reports that (the host lives on)
    assert "load_error" not in out and out["error"] and out["rows"] == [], out


# ----------------------------------------------------------------------------------------------
# fmu-manipulation-toolbox


def tool(name):
    exe = Path(sys.executable).parent / name
    if not exe.is_file():
        pytest.skip(f"{name} (fmu-manipulation-toolbox) is not installed")
    return exe


@pytest.mark.parametrize("fmi", VERSIONS)
def test_fmutool_check_finds_no_problem(fmus, fmi):
    proc = run([tool("fmutool"), "-input", fmus[fmi], "-check"])
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0 and f"No semantic error against the FMI-{fmi} standard" in out, out[-3000:]
    assert "ERROR" not in out.upper().replace("NO SEMANTIC ERROR", ""), out[-3000:]


@pytest.mark.parametrize("outer", VERSIONS)
@pytest.mark.parametrize("fmi", VERSIONS)
def container_fmu(finger, folder, outer, stop_at_angle=True):
    """fmucontainer's container FMU (FMI ``outer``, a C++ FMU that hosts the other) of the ``finger`` FMU in
    ``folder``, exposing the joint angles; its parameters keep the finger's under the prefix ``finger.``.
    ``stop_at_angle=False`` fixes the stop request off when building (Boolean parameters cannot cross FMI
    versions)."""
    shutil.copy(finger, folder / "finger.fmu")
    rules = ["rule;from_fmu;from_port;to_fmu;to_port", "FMU;finger.fmu;;;"]
    rules += [f"OUTPUT;finger.fmu;{n};;{n}" for n in THETAS]
    if not stop_at_angle:
        rules.append("START;finger.fmu;stop_at_angle;false;")
    (folder / "rules.csv").write_text("\n".join(rules) + "\n")
    proc = run(
        [
            tool("fmucontainer"),
            "-container",
            "rules.csv:0.001",
            "-auto-parameter",
            "-fmi",
            outer,
            "-fmu-directory",
            folder,
        ],
        cwd=folder,
    )
    container = folder / "rules.fmu"
    assert proc.returncode == 0 and container.is_file(), proc.stdout[-3000:] + proc.stderr[-3000:]
    return container


def test_the_ecos_csv_reader_takes_stale_string_bytes_in_its_stride(tmp_path):
    """Stale String bytes with commas and newlines (the container's, docs/FMU.md) split an ecos CSV's lines; the
    reader still gives every record's numbers, and only them."""
    from hosts import read_ecos_csv

    head = "iterations, time, instance::theta_MCP[REAL], instance::theta_PIP[REAL], instance::theta_DIP[REAL], "
    head += "instance::slack_FDS[BOOL], instance::finger.drive[STR], instance::finger.passive.history_sign[STR]"
    rows = [f"{k}, {k * 0.001:.6f}, 0.{k}1, 0.{k}2, 0.{k}3, 0, length, paper" for k in range(4)]
    rows[1] = rows[1].replace("length, paper", 'le,n\n3, 9.9, 9.9\ngth, pa"per')
    rows[2] = rows[2].replace("paper", "\n\n, ,")
    (tmp_path / "x.csv").write_text("\n".join([head, *rows]) + "\n")
    data = read_ecos_csv(tmp_path / "x.csv")
    expected = [[k * 0.001, float(f"0.{k}1"), float(f"0.{k}2"), float(f"0.{k}3")] for k in range(4)]
    np.testing.assert_array_equal(data, expected)


def test_a_container_in_the_ecos_command_line_runs_like_the_finger(fmus, reference, tmp_path):
    """A C++ master (ecos) hosting a C++ container FMU hosting the finger: the finger's `exufinger fmu host`
    environment is all it needs."""
    from hosts import ecos_executable, read_ecos_csv, run_ecos

    container = container_fmu(fmus[2], tmp_path, 2, stop_at_angle=False)
    proc = run_ecos(ecos_executable(tmp_path), container, tmp_path, STOP, env_of=fmus[2])
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    data = read_ecos_csv(tmp_path / f"{container.stem}.csv")
    assert len(data) >= round(STOP / 1e-3) - 1
    assert np.abs(data[:, 1:] - thetas(reference[2])[: len(data)]).max() < 1e-6  # the CSV's 6 decimals of rad


@pytest.mark.parametrize("outer", VERSIONS)
@pytest.mark.parametrize("fmi", VERSIONS)
def test_a_container_fmu_of_the_finger_runs_like_the_finger(fmus, reference, tmp_path, fmi, outer):
    container = container_fmu(fmus[fmi], tmp_path, outer, stop_at_angle=fmi == outer)
    start = {} if fmi != outer else {"finger.stop_at_angle": False}
    script = (
        "import json, sys, fmpy; r = fmpy.simulate_fmu(sys.argv[1], stop_time=%r, output_interval=1e-3, "
        "start_values=json.loads(sys.argv[2])); print(json.dumps([r[n].tolist() for n in %r]))" % (STOP, THETAS)
    )
    proc = run([sys.executable, "-c", script, container, json.dumps(start)])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    got = np.array(json.loads(proc.stdout.splitlines()[-1])).T
    deviation = np.degrees(np.abs(got - thetas(reference[fmi])[: len(got)])).max()
    assert len(got) == round(STOP / 1e-3) + 1 and deviation < 1e-6, (len(got), deviation)


ECOSPY = """
    import json, sys
    import ecospy

    structure = ecospy.EcosSimulationStructure()
    structure.add_model("finger", sys.argv[1])
    structure.add_parameter_set("run", {"finger::stop_at_angle": False})
    rows = []
    with ecospy.EcosSimulation(structure=structure, step_size=1e-3) as sim:
        sim.init(parameter_set="run")
        for _ in range(int(sys.argv[2])):
            sim.step()
            rows.append([sim.get_real(f"finger::theta_{j}") for j in ("MCP", "PIP", "DIP")])
        sim.terminate()
    print(json.dumps(rows))
    """


@pytest.mark.parametrize("fmi", VERSIONS)
def test_ecospy_in_a_process_of_its_own_matches_fmpy_and_exits_cleanly(fmus, reference, fmi):
    pytest.importorskip("ecospy")
    proc = run([sys.executable, "-c", textwrap.dedent(ECOSPY), fmus[fmi], round(STOP / 1e-3)])
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    rows = np.array(json.loads(proc.stdout.splitlines()[-1]))
    deviation = np.degrees(np.abs(rows - thetas(reference[fmi], slice(1, None)))).max()
    assert deviation < 1e-6, deviation
