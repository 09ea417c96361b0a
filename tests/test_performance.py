"""The fast paths stay correct: symbolic user functions reproduce the Python reference, sweeps return the
rows of the runs they stand for (serial, multiprocessing, MPI), the population example and the benchmark
suite run. The speed targets themselves are measured by benchmarks/run.py, not here."""

import importlib.util
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import exudyn as exu
import numpy as np
import pytest
from helpers import PAPER_TENDONS, on_reference

import exufinger as ef
from exufinger.cli.app import main
from exufinger.model.passive import joint_torque
from exufinger.model.symbolic import (
    KEEP_ALIVE,
    bound_function,
    generalized_torques,
    joint_torques_from_generalized,
    release,
)
from exufinger.params import ParameterError, with_overrides
from exufinger.studies.sweep import grid_design, random_design, sweep

ROOT = Path(__file__).resolve().parents[1]

ANGLE_TOL_DEG = 1e-6
"""Symbolic vs Python joint angles. Measured at most 1.7e-8 deg over whole Fig. 6/Fig. 7/sensitivity runs:
both converge each step's Newton iteration to exudyn's tolerance (relative 1e-8), with different
Jacobians (the GenericODE2 sees the relative reading's coupling, the torsional connectors do not)."""
TENSION_TOL_N = 1e-4
"""Rope tensions [N] (up to ~10 N): the same Newton-tolerance origin, magnified by the stiff rope."""


def symbolic(overrides=None):
    """``overrides`` on the reference numerics with symbolic user functions (the other side: ``reference``)."""
    return on_reference({**(overrides or {}), "simulation.user_functions": "symbolic"})


def assert_same_run(a: ef.Result, b: ef.Result):
    assert a.stop_reason == b.stop_reason
    np.testing.assert_array_equal(a.time, b.time)
    for j in ef.JOINTS:
        dev = np.abs(a[f"theta_{j}_deg"] - b[f"theta_{j}_deg"]).max()
        assert dev < ANGLE_TOL_DEG, (j, dev)
    for t in PAPER_TENDONS:
        assert np.abs(a[f"tension_{t}"] - b[f"tension_{t}"]).max() < TENSION_TOL_N


@pytest.mark.parametrize(
    "overrides",
    [
        {},  # the defaults: relative, paper
        {"passive.static_argument": "own", "passive.history_sign": "damping"},  # the other readings
    ],
)
def test_symbolic_equals_python_on_fig6(overrides):
    py = ef.simulate("fig6-passive", overrides=on_reference(overrides))
    sym = ef.simulate("fig6-passive", overrides=symbolic(overrides))
    assert_same_run(py, sym)
    assert min(py.change_deg().values()) > 10.0  # all three joints moved: the comparison saw real motion


def test_the_inner_user_function_call_of_the_relative_reading_changes_nothing():
    """The Python reference's inner call (Exudyn computing the proximal connector's rotation output calls its
    user function; it returns 0 at once, docs/PERFORMANCE.md) gives the trajectory of user functions that
    always compute their torque, bit for bit."""
    from exufinger.model import build as build_module
    from exufinger.model import passive as passive_module

    class NeverSet(list):  # a flag no user function can raise: every call computes its torque
        def __setitem__(self, index, value):
            pass

    params = ef.scenario_params("fig6-passive", overrides=on_reference({"simulation.t_end": 0.2}))
    models = [ef.build_model(params), ef.build_model(params)]
    springs = models[1].springs
    flag = NeverSet([False])
    for i, j in enumerate(("MCP", "PIP", "DIP")):
        kernel = passive_module.joint_kernel(params.passive.joint(j), params.passive.history_sign)
        prox = springs[("MCP", "PIP")[i - 1]] if i > 0 else None
        uf = build_module._passive_user_function(i, kernel, prox, models[1].history, flag)
        models[1].mbs.SetObjectParameter(springs[j], "springTorqueUserFunction", uf)
    states = []
    for model in models:
        stepper = ef.Stepper(model)
        for k in range(1, 201):
            stepper.advance(k * 1e-3)
        states.append(model.coordinates())
        stepper.finalize()
    assert states[0] == states[1]
    assert math.degrees(models[0].joint_state()[0][1]) > 20  # the PIP flexed: the relative term was exercised


def test_symbolic_equals_python_with_interpolated_history_and_scaled_joint():
    # a delay that is no multiple of the step exercises the history interpolation
    ov = {"passive.history_delay": 0.0037, "passive.PIP.scale": 1.5, "simulation.t_end": 0.3}
    assert_same_run(
        ef.simulate("fig6-passive", overrides=on_reference(ov)), ef.simulate("fig6-passive", overrides=symbolic(ov))
    )


def test_symbolic_without_passive_torque_is_bitwise_the_reference():
    """Only the drive is symbolic then: s0 + v*(t - t0) evaluates to the same doubles."""
    ov = {"simulation.t_end": 0.15}
    a = ef.simulate("fig5-no-passive", overrides=on_reference(ov))
    b = ef.simulate("fig5-no-passive", overrides=symbolic(ov))
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("drive", ["length", "force"])
def test_symbolic_drive_follows_changes_between_chunks(drive):
    """The drive is changed between advance() calls (as the FMU does); both variants follow it (at the same
    fixed steps of the reference numerics)."""
    finals = []
    reference = ef.with_numerics(ef.default_params(), "reference")
    for uf in ("python", "symbolic"):
        params = ef.scenario_params("fig6-passive", reference, {"simulation.user_functions": uf})
        model = ef.build_model(params, drive=drive)
        stepper = ef.Stepper(model)
        for k in range(1, 61):
            t = 0.002 * k
            if drive == "length":
                s_now = model.drive.shortening("FDS", stepper.t), model.drive.shortening("FDP", stepper.t)
                model.drive.s0 = {"FDS": s_now[0], "FDP": s_now[1]}
                model.drive.v = {"FDS": 0.02 + 0.02 * (k % 3), "FDP": 0.05}
                model.drive.t0 = stepper.t
            else:
                model.drive.force = {"FDS": 1.0 + 0.5 * (k % 4), "FDP": 2.0}
            stepper.advance(t)
        stepper.finalize()
        finals.append(np.degrees(model.joint_state()[0]))
    assert np.abs(finals[0] - finals[1]).max() < ANGLE_TOL_DEG
    assert np.abs(finals[0] - np.array(params.initial.angles_deg())).max() > 2.0


@pytest.mark.parametrize("reading, sign", [("relative", "paper"), ("own", "damping")])
def test_generalized_torques_are_eq1(reading, sign):
    """The function that is recorded, evaluated on floats, against exufinger.model.passive (1e-14 N m)."""
    p = with_overrides(
        ef.default_params(),
        {"passive.static_argument": reading, "passive.history_sign": sign, "passive.DIP.scale": 1.3},
    ).passive
    rng = np.random.default_rng(1)
    for _ in range(20):
        theta = rng.uniform(-0.3, 1.5, 3)
        omega = rng.uniform(-5, 5, 3)
        delayed = theta + rng.uniform(-0.05, 0.05, 3)
        phi = -np.cumsum(theta)  # absolute rotations: flexion is about -z
        phi_t = -np.cumsum(omega)
        tau = joint_torques_from_generalized(generalized_torques(p, phi, phi_t, delayed))
        expected = [joint_torque(p, j, theta, omega[i], delayed[i]) for i, j in enumerate(ef.JOINTS)]
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-14)


def test_recorded_function_applies_eq1_along_a_run():
    """In the Exudyn model the recorded function, at its nodes' state, gives FingerModel.passive_torques
    (eq. (1) from the rigid-body state and the history): the constraints hold the copies (1e-12 N m)."""
    params = ef.scenario_params("fig6-passive", overrides=symbolic({"simulation.t_end": 0.2}))
    model = ef.build_model(params)
    item = model.springs["PIP"]
    assert all(model.springs[j] == item for j in ef.JOINTS)
    nodes = model.mbs.GetObject(item)["nodeNumbers"]
    uf = bound_function(model.mbs, item, "forceUserFunction")
    stepper = ef.Stepper(model)
    for k in range(1, 21):
        stepper.advance(0.01 * k)
        q = [float(model.mbs.GetNodeOutput(n, exu.OutputVariableType.Coordinates)) for n in nodes]
        q_t = [float(model.mbs.GetNodeOutput(n, exu.OutputVariableType.Coordinates_t)) for n in nodes]
        applied = joint_torques_from_generalized(uf.Evaluate(model.mbs, stepper.t, int(item), q, q_t))
        np.testing.assert_allclose(applied, model.passive_torques(stepper.t), rtol=0, atol=1e-12)
    stepper.finalize()
    assert math.degrees(model.joint_state()[0][1]) > 10
    release(model.mbs)
    assert KEEP_ALIVE not in model.mbs.variables
    assert model.mbs.GetObjectParameter(item, "forceUserFunction") == 0


# ----------------------------------------------------------------------------------------------
# sweeps

FAST = {"simulation.stop_angle_deg": 35.0}


def test_designs():
    grid = grid_design({"a": [1, 2], "b": ["x", "y", "z"]})
    assert grid == [
        {"a": 1, "b": "x"},
        {"a": 1, "b": "y"},
        {"a": 1, "b": "z"},
        {"a": 2, "b": "x"},
        {"a": 2, "b": "y"},
        {"a": 2, "b": "z"},
    ]
    r = random_design({"u": (1.0, 2.0), "v": (-3.0, -2.0)}, 50, seed=4)
    assert r == random_design({"u": (1.0, 2.0), "v": (-3.0, -2.0)}, 50, seed=4)
    assert all(1.0 <= p["u"] <= 2.0 and -3.0 <= p["v"] <= -2.0 for p in r)
    assert len({p["u"] for p in r}) == 50


def test_sweep_rows_are_the_runs_and_parallel_equals_serial():
    design = grid_design({"tendon.FDS.speed": [0.032, 0.037], "passive.static_argument": ["relative", "own"]})
    serial = sweep(design, "fig6-passive", overrides=FAST, workers=1)
    assert serial.backend == "serial" and len(serial.rows) == 4 and not serial.failed()
    for row, point in zip(serial.rows, design):
        direct = ef.simulate("fig6-passive", overrides={**FAST, **point})
        assert row["t_stop"] == direct.t_stop and row["stop_reason"] == direct.stop_reason
        for j in ef.JOINTS:
            assert row[f"change_{j}_deg"] == direct.change_deg()[j]
        for t in PAPER_TENDONS:
            assert row[f"max_tension_{t}"] == max(0.0, float(direct[f"tension_{t}"].max()))  # slack: 0
    parallel = sweep(design, "fig6-passive", overrides=FAST, workers=2)
    assert parallel.backend == "multiprocessing"
    assert parallel.rows == serial.rows


def test_sweep_rejects_an_invalid_point_before_running():
    with pytest.raises(ParameterError, match=r"sweep point 1 .*tendon\.FDS\.speed = -0\.1: out of range"):
        sweep([{"tendon.FDS.speed": 0.03}, {"tendon.FDS.speed": -0.1}], "fig6-passive")
    # valid values that the model build refuses in combination (the moment-arm ropes without a PIP sheave)
    with pytest.raises(ParameterError, match=r"sweep point 1 .*simulation\.rope_model = 'moment_arm'"):
        sweep(
            [{"routing.pulleys.proximal": True}, {"routing.pulleys.proximal": False}],
            "fig6-passive",
            overrides={"simulation.rope_model": "moment_arm"},
        )


def test_cli_sweep_writes_table_json_and_plot(tmp_path, capsys):
    assert (
        main(
            [
                "sweep",
                "fig6-passive",
                "--grid",
                "passive.static_argument=relative,own",
                "--workers",
                "1",
                "--progress",  # the serial progress goes to stderr: stdout stays one JSON document
                "--set",
                "simulation.stop_angle_deg=35",
                "--out",
                str(tmp_path),
                "--json",
            ]
        )
        == 0
    )
    captured = capsys.readouterr()
    table = json.loads(captured.out)
    assert "run  2 / 2" in captured.err, captured.err
    assert table["schema"] == "exufinger-sweep/1" and table["keys"] == ["passive.static_argument"]
    assert [r["passive.static_argument"] for r in table["rows"]] == ["relative", "own"]
    lines = (tmp_path / "sweep.csv").read_text().splitlines()
    assert lines[0].startswith("index,passive.static_argument,t_stop [s],stop_reason,change_MCP_deg [deg]")
    assert len(lines) == 3
    assert json.loads((tmp_path / "sweep.json").read_text())["rows"] == table["rows"]
    assert (tmp_path / "sweep.png").read_bytes()[:4] == b"\x89PNG"


def test_cli_sweep_bad_grid_is_one_line_error(capsys):
    assert main(["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=0.03:x:3"]) == 2
    assert "LO and HI must be finite numbers" in capsys.readouterr().err


@pytest.mark.skipif(shutil.which("mpiexec") is None, reason="mpiexec not installed (Debian: openmpi-bin)")
def test_mpi_sweep_under_mpiexec_matches_serial(tmp_path):
    grid = "tendon.FDS.speed=0.032:0.037:3"
    cmd = [
        "mpiexec",
        "--allow-run-as-root",
        "--oversubscribe",
        "-n",
        "2",
        sys.executable,
        "-m",
        "mpi4py.futures",
        "-m",
        "exufinger.cli.app",
        "sweep",
        "fig6-passive",
        "--mpi",
        "--grid",
        grid,
        "--set",
        "simulation.stop_angle_deg=35",
        "--out",
        str(tmp_path),
        "--json",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    table = json.loads(proc.stdout)
    assert table["backend"] == "mpi" and table["workers"] == 1 and len(table["rows"]) == 3
    serial = sweep(grid_design({"tendon.FDS.speed": [0.032, 0.0345, 0.037]}), "fig6-passive", overrides=FAST)
    for mpi_row, row in zip(table["rows"], serial.rows):
        assert mpi_row["tendon.FDS.speed"] == pytest.approx(row["tendon.FDS.speed"], abs=1e-15)
        for j in ef.JOINTS:
            assert mpi_row[f"change_{j}_deg"] == pytest.approx(row[f"change_{j}_deg"], abs=1e-12)


# ----------------------------------------------------------------------------------------------
# population example, benchmark suite


def load_example(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "examples" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_population_example_samples_table1_and_reports_the_spread(tmp_path):
    population = load_example("population")
    big = population.sample_fingers(4000, seed=3)
    base = ef.default_params()
    for seg, sd in population.LENGTH_SD.items():
        lengths = np.array([f[f"segment.{seg}.length"] for f in big])
        assert lengths.mean() == pytest.approx(base.segment.phalanx(seg).length, abs=4 * sd / math.sqrt(4000))
        assert lengths.std() == pytest.approx(sd, rel=0.05)
        k = big[0][f"segment.{seg}.length"] / base.segment.phalanx(seg).length
        assert big[0][f"segment.{seg}.mass"] == pytest.approx(base.segment.phalanx(seg).mass * k**3)
        assert big[0][f"segment.{seg}.inertia"] == pytest.approx(base.segment.phalanx(seg).inertia * k**5)
    res = population.run(n=4, seed=5, workers=1, out=tmp_path)
    assert res.stats["n"] == 4 and res.stats["failed"] == 0
    changes = np.array([r["change_MCP_deg"] for r in res.table.rows])
    assert res.stats["MCP"]["min"] == changes.min() and res.stats["MCP"]["max"] == changes.max()
    assert np.ptp(changes) > 0  # different fingers, different MCP flexion
    for name in ("sweep.csv", "sweep.json", "sweep.png", "population.png"):
        assert (tmp_path / name).is_file()


def test_benchmark_suite_quick_run_writes_its_json(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "run.py"),
            "--quick",
            "--only",
            "step_cost,sweep,breakdown,scaling",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    res = json.loads(out.read_text())
    assert res["schema"] == "exufinger-benchmarks/1" and res["quick"] is True
    variants = res["step_cost"]["variants"]
    assert set(variants) == {"python", "symbolic", "symbolic_moment_arm", "symbolic_moment_arm_tree", "floor"}
    assert all(v["us_per_step"] > 0 and v["newton_iterations_per_step"] >= 1 for v in variants.values())
    # the same trajectory for python and symbolic, a different one for the linear-spring floor
    assert np.allclose(variants["python"]["final_deg"], variants["symbolic"]["final_deg"], rtol=0, atol=2e-3)
    assert np.allclose(
        variants["symbolic"]["final_deg"], variants["symbolic_moment_arm"]["final_deg"], rtol=0, atol=2e-3
    )
    assert np.allclose(  # the same chain in joint coordinates
        variants["symbolic_moment_arm"]["final_deg"],
        variants["symbolic_moment_arm_tree"]["final_deg"],
        rtol=0,
        atol=1e-4,
    )
    assert res["machine"]["python_loop_ms_start"] > 0 and res["machine"]["python_loop_ms_end"] > 0
    assert (
        res["sweep"]["workers_1"]["backend"] == "serial" and res["sweep"]["workers_2"]["backend"] == "multiprocessing"
    )
    assert res["sweep"]["speedup_2_workers"] > 0
    scaling = res["scaling"]
    assert [r["simulated_s"] for r in scaling["simulated_time"]["rows"]] == [0.625, 1.25]
    assert {(r["points"], r["workers"]) for r in scaling["sweep_size"]["rows"]} == {(2, 1), (2, 2), (4, 1), (4, 2)}
    assert 0.0 <= scaling["sweep_size"]["outside_share_serial"] < 1.0
    parts = res["breakdown"]
    assert parts["steps"] == 20 and parts["integration_steps_per_do_step"] >= 1
    assert all(parts[f"{p}_us"] > 0 for p in ("solve_steps", "checks", "python_other", "outputs"))
    assert parts["solve_steps_us"] + parts["checks_us"] + parts["python_other_us"] == pytest.approx(parts["do_step_us"])


@pytest.mark.slow
def test_benchmark_fmu_section_quick_run(tmp_path):
    out = tmp_path / "bench.json"
    proc = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks" / "run.py"), "--quick", "--only", "fmu", "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    fmu = json.loads(out.read_text())["fmu"]
    from exufinger.cosim.variables import fmu_variables

    names = ("finger", "finger_reeving", "finger_reference_numerics", "finger_symbolic_fixed", "finger_excitation")
    assert set(fmu) >= {*names, "empty"}
    for name in (*names, "empty"):
        for form in ("do_step", "with_io"):
            assert "error" not in fmu[name][form], fmu[name][form]
            assert fmu[name][form]["steps"] == 20 and fmu[name][form]["real_time_factor"] > 0
    real_outputs = sum(v.causality == "output" and v.type == "Real" for v in fmu_variables())
    assert fmu["finger"]["with_io"]["outputs_read"] == real_outputs == fmu["empty"]["with_io"]["outputs_read"]
    assert fmu["finger_excitation"]["with_io"]["inputs_set"] == 4  # the two lengths and the two excitations
    assert fmu["finger"]["params"]["simulation.step_control"] == "adaptive"
    assert fmu["finger"]["params"]["simulation.rope_model"] == "moment_arm"
    assert fmu["finger_reeving"]["params"]["simulation.rope_model"] == "reeving"
    assert fmu["finger_reference_numerics"]["params"]["simulation.step_control"] == "fixed"
