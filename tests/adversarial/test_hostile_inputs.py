"""Hostile inputs found by a black-box pass over the command line and the API (about 500 cases): each is
refused in one line (exit 2), ends as a simulation error (exit 3) or raises a ParameterError, and no file a
command does not own is touched."""

import dataclasses
import json
import os
import stat
import subprocess
import sys
import zipfile

import pytest

import exufinger as ef

HUGE_INT = "1" * 5000
"""An integer of more than the 4300 digits Python converts by default."""


def cli(*args, cwd=None, env=None, timeout=120):
    proc = subprocess.run([sys.executable, "-m", "exufinger", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=timeout)  # fmt: skip
    return proc.returncode, proc.stdout, proc.stderr


def one_line(code, err, expected_code=2):
    assert code == expected_code, (code, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["run", "fig6-passive", "--set", f"rope.axial_stiffness={HUGE_INT}"], "rope.axial_stiffness ="),
        (["params", "--set", "segment.middle.length=-1" + "0" * 400], "segment.middle.length"),
        (["sweep", "fig6-passive", "--grid", f"tendon.FDS.speed={HUGE_INT}"], "tendon.FDS.speed"),
        (["sweep", "fig6-passive", "--random", "tendon.FDS.speed=-inf:inf"], "finite numbers"),
        (["sweep", "fig6-passive", "--random", "tendon.FDS.speed=nan:nan"], "finite numbers"),
        (["sweep", "fig6-passive", "--random", "tendon.FDS.speed=-1e308:1e308"], "wider than a float"),
        (["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=0:1" + "0" * 400 + ":2"], "finite numbers"),
        (["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=-inf:inf:3"], "finite numbers"),
        (
            ["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=0.03", "--grid", "tendon.FDS.speed=0.04,0.05"],
            "given more than once",
        ),
        (["moment-arms", "--set", "routing.clearance=1e-9"], "path length jumps"),
        (["run", "fig6-passive", "--set", "simulation.stop_angle_deg=10"], "would stop at t = 0"),
        (
            ["params", "sens-mcp-radius", "--set", "tendon.FDP.moment_arm={MCP=0.015,PIP=0.0077,DIP=0.0054}"],
            "is set by scenario sens-mcp-radius",
        ),
    ],
)
def test_hostile_command_lines_are_refused_in_one_line(args, fragment):
    code, _, err = cli(*args)
    one_line(code, err)
    assert fragment in err, err


def test_a_folded_finger_without_joint_limits_is_a_simulation_error():
    code, _, err = cli("run", "fig5-no-passive", "--set", "simulation.stop_angle_deg=180",
                       "--set", "joint_limits.enabled=false")  # fmt: skip
    one_line(code, err, 3)
    assert "a posture no finger can take" in err, err


def test_undecodable_argument_bytes_are_echoed_not_a_crash(tmp_path):
    env = {**os.environ, "PYTHONIOENCODING": "utf-8"}
    proc = subprocess.run([sys.executable, "-m", "exufinger", "params", "--toml", "--set", b"citation=\xff"],
                          capture_output=True, env=env, timeout=120)  # fmt: skip
    assert proc.returncode == 0 and b"Traceback" not in proc.stderr, proc.stderr


@pytest.mark.parametrize(
    "record, fragment",
    [('{"libpython": "/x"}', "not the Python home"), ("[" * 100000 + "]" * 100000, "RecursionError")],
)
def test_fmu_host_refuses_a_crafted_build_record(tmp_path, record, fragment):
    fmu = tmp_path / "x.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("resources/exufinger_host.json", record)
    code, _, err = cli("fmu", "host", str(fmu))
    one_line(code, err)
    assert fragment in err, err


def test_fmu_check_refuses_a_zip_without_a_model_description(tmp_path):
    fmu = tmp_path / "x.fmu"
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("x.txt", "x")
    code, _, err = cli("fmu", "check", str(fmu))
    one_line(code, err)
    assert "no modelDescription.xml" in err


P = ef.default_params()


@pytest.mark.parametrize(
    "call",
    [
        lambda: ef.load_params(None),
        lambda: ef.load_params(1),
        lambda: ef.load_params(b"/dev/null"),
        lambda: ef.load_params("a\0b"),
        lambda: ef.simulate([]),
        lambda: ef.scenario_params(["a"]),
        lambda: ef.build_model(None),
        lambda: ef.build_model(dict),
        lambda: ef.run_params(dict),
        lambda: ef.validate(None),
        lambda: ef.build_model(dataclasses.replace(P, routing=dataclasses.replace(P.routing, guide_offset="x"))),
        lambda: ef.build_model(dataclasses.replace(P, passive=None)),
        lambda: ef.build_model(P, "x"),
    ],
)
def test_odd_api_arguments_raise_a_parameter_error(call):
    with pytest.raises((ef.ParameterError, ef.UnknownScenario)):
        call()


@pytest.mark.parametrize("table", ["passive", "simulation", "tendon", "routing", "initial", "joint_limits"])
def test_a_missing_table_is_a_validation_problem(table):
    problems = ef.validate(dataclasses.replace(P, **{table: None}))
    if table == "tendon":  # the tendons are a table of named tables
        assert problems == ["tendon = None: expected a table of named Tendon tables"]
    else:
        assert problems == [f"{table} = None: expected a table of {type(getattr(P, table)).__name__} parameters"]


# ---------------------------------------------------------------------------------------------- files

SWEEP = ["sweep", "fig5-no-passive", "--grid", "tendon.FDS.speed=0.03,0.031", "--workers", "1"]


def test_reproduce_refuses_a_folder_with_other_files_even_nested(tmp_path):
    (tmp_path / "r" / "runs").mkdir(parents=True)
    (tmp_path / "r" / "runs" / "notes.txt").write_text("mine")
    (tmp_path / "r" / "holiday.png").write_text("mine")
    code, _, err = cli("reproduce", "--out", "r", cwd=tmp_path)
    one_line(code, err)
    assert "holiday.png, runs/notes.txt" in err
    assert (tmp_path / "r" / "runs" / "notes.txt").read_text() == "mine"


def test_a_symlinked_output_folder_is_written_through_the_link(tmp_path):
    (tmp_path / "real").mkdir()
    (tmp_path / "lnk").symlink_to("real")
    code, _, err = cli(*SWEEP, "--out", "lnk", cwd=tmp_path)
    assert code == 0, err
    assert (tmp_path / "lnk").is_symlink() and (tmp_path / "real" / "sweep.csv").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["lnk", "real"]


@pytest.mark.parametrize("out", [".", ".."])
def test_the_current_folder_is_not_replaced(tmp_path, out):
    (tmp_path / "w").mkdir()
    code, _, err = cli(*SWEEP, "--out", out, cwd=tmp_path / "w")
    one_line(code, err)
    assert "is the current folder or contains it" in err


def test_a_long_output_folder_name_works(tmp_path):
    name = "d" * 250
    code, _, err = cli(*SWEEP, "--out", name, cwd=tmp_path)
    assert code == 0, err
    assert sorted(p.name for p in (tmp_path / name).iterdir()) == ["sweep.csv", "sweep.json", "sweep.png"]


def test_run_checks_both_result_files_before_it_writes_either(tmp_path):
    (tmp_path / "o" / "fig5-no-passive.json").mkdir(parents=True)
    code, _, err = cli("run", "fig5-no-passive", "--out", "o", cwd=tmp_path)
    one_line(code, err)
    assert "o/fig5-no-passive.json: exists and is not a regular file" in err, err
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["fig5-no-passive.json"]  # no new CSV


def test_calibrate_refuses_an_impossible_output_before_the_fit(tmp_path):
    (tmp_path / "afile").write_text("")
    code, _, err = cli("calibrate", "--out", "afile/x.json", cwd=tmp_path, timeout=30)
    one_line(code, err)


def test_a_result_file_behind_a_symlink_is_written_through_it(tmp_path):
    (tmp_path / "o").mkdir()
    (tmp_path / "target.json").write_text("{}")
    (tmp_path / "o" / "fig5-no-passive.json").symlink_to(tmp_path / "target.json")
    code, _, err = cli("run", "fig5-no-passive", "--out", "o", cwd=tmp_path)
    assert code == 0, err
    assert (tmp_path / "o" / "fig5-no-passive.json").is_symlink()
    assert json.loads((tmp_path / "target.json").read_text())["scenario"] == "fig5-no-passive"


def test_an_fmu_gets_normal_permissions_and_any_case_suffix(tmp_path):
    code, _, err = cli("fmu", "build", "--out", "x.FMU", cwd=tmp_path)
    assert code == 0, err
    mode = stat.S_IMODE((tmp_path / "x.FMU").stat().st_mode)
    umask = os.umask(0)
    os.umask(umask)
    assert mode == 0o666 & ~umask


def test_a_sweep_whose_every_point_fails_is_a_simulation_error(tmp_path):
    code, _, err = cli("sweep", "fig6-passive", "--grid", "simulation.output_interval=0.1,0.2", "--workers", "1",
                       "--out", "s", cwd=tmp_path)  # fmt: skip
    assert code == 3 and "every point of the sweep failed" in err, err
    assert (tmp_path / "s" / "sweep.csv").is_file()  # the table of the failures is still written


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--set", "simulation.t_end=0.05"], "did not reach the stop angle"),
        (["--start-from-params", "--set", "tendon.FDS.moment_arm.MCP=0.02"], "outside the literature bounds"),
    ],
)
def test_calibrate_refuses_what_it_cannot_fit(args, fragment):
    code, _, err = cli("calibrate", *args, timeout=60)
    one_line(code, err)
    assert fragment in err, err
