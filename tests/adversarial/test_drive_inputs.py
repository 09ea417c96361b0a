"""Bad drive inputs of the muscle and force drives (docs/MUSCLE.md): refused before anything runs, in one line
that names the field (CLI exit 2, nothing written; API ParameterError), and refused by the FMU per docs/FMU.md."""

import math
import subprocess
import sys

import numpy as np
import pytest

import exufinger as ef

CSV_CASES = {
    "no time column": ("FDS,FDP\n0,0\n", "missing columns (expected the header time,<tendon>,..."),
    "no tendon column": ("time\n0\n", "missing columns"),
    "not a tendon name": ("time,FDS,F D P\n0,0,0\n", "column(s) 'F D P' are no tendon names"),
    "a tendon the parameters lack": ("time,FDS,FDP,EDC\n0,0,0,0\n", "drive.EDC: unknown key (known: mode, FDS, FDP)"),
    "not a number": ("time,FDS,FDP\n0,0,0\n1,x,0\n", "line 3, column FDS: 'x' is not a number"),
    "short row": ("time,FDS,FDP\n0,0\n", "line 2: 2 values, expected 3"),
    "decreasing times": ("time,FDS,FDP\n1,0,0\n0.5,0.1,0.1\n", "drive.FDS[1] = [0.5, 0.1]: times must increase"),
    "nan": ("time,FDS,FDP\n0,nan,0\n", "drive.FDS[0] = [0.0, nan]: expected [time_s, value], two finite numbers"),
    "inf": ("time,FDS,FDP\n0,0,inf\n", "drive.FDP[0] = [0.0, inf]: expected [time_s, value], two finite numbers"),
    "above 1": ("time,FDS,FDP\n0,0,1.5\n", "drive.FDP[0] = [0.0, 1.5]: excitation 1.5 out of range"),
    "negative": ("time,FDS,FDP\n0,-0.1,0\n", "drive.FDS[0] = [0.0, -0.1]: excitation -0.1 out of range"),
    "empty": ("", "empty (expected the header time,<tendon>,..., e.g. time,FDS,FDP)"),
    "header only": ("time,FDS,FDP\n", "no data rows"),
    "column twice": ("time,FDS,FDP,FDS\n0,0,0,0.9\n", "column(s) FDS given twice"),
}


def cli(*args, cwd=None):
    cmd = [sys.executable, "-m", "exufinger", *map(str, args)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=cwd)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.parametrize("case", CSV_CASES)
def test_a_bad_drive_csv_is_refused_in_one_line_and_nothing_is_written(tmp_path, case):
    content, fragment = CSV_CASES[case]
    (tmp_path / "drive.csv").write_text(content)
    out = tmp_path / "out"
    code, _, err = cli(
        "run", "fig6-passive", "--set", "drive.mode=excitation", "--drive-csv", tmp_path / "drive.csv", "--out", out
    )
    assert code == 2 and fragment in err, (code, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or list(out.iterdir()) == []


@pytest.mark.parametrize(
    "setting, fragment",
    [
        ("drive.FDS=[[0,0],[0,1]]", "drive.FDS[1] = [0, 1]: times must increase"),
        ("drive.FDS=[]", "drive.FDS = []: expected a list of 1 to 100000"),
        ("drive.FDS=0.5", "drive.FDS = 0.5: expected a list"),
        ("drive.FDS=[[0,0,0]]", "drive.FDS[0] = [0, 0, 0]: expected [time_s, value]"),
        ("drive.FDS=[['a',1]]", "drive.FDS[0] = ['a', 1]: expected [time_s, value]"),
        ("drive.mode=muscles", "drive.mode = 'muscles': not one of length, force, excitation, stimulation"),
    ],
)
def test_a_bad_drive_table_on_the_command_line_is_refused(setting, fragment):
    code, _, err = cli("run", "fig6-passive", "--set", "drive.mode=excitation", "--set", setting)
    assert code == 2 and fragment in err, (code, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_drive_tables_in_the_length_drive_are_refused(tmp_path):
    (tmp_path / "d.csv").write_text("time,FDS,FDP\n0,0.1,0.1\n")
    code, _, err = cli("run", "fig6-passive", "--drive-csv", tmp_path / "d.csv")
    assert code == 2 and "drive.mode is 'length'" in err and len(err.strip().splitlines()) == 1, err


def test_a_long_table_is_named_not_echoed():
    with pytest.raises(ef.ParameterError) as info:
        ef.with_overrides(ef.default_params(), {"drive.FDS": [[float(k), 0.0] for k in range(100_001)]})
    assert "a list of 100001 rows" in str(info.value) and len(str(info.value)) < 300


def test_a_csv_with_a_byte_order_mark_and_spaces_is_read(tmp_path):
    from exufinger.params import drive_tables_from_csv

    f = tmp_path / "d.csv"
    f.write_text("\ufefftime , FDS, FDP\n0, 0 ,0\n\n0.5, 0.05, 0.04\n", encoding="utf-8")
    assert drive_tables_from_csv(f) == {"drive.FDS": [[0.0, 0.0], [0.5, 0.05]], "drive.FDP": [[0.0, 0.0], [0.5, 0.04]]}


@pytest.mark.parametrize(
    "table, fragment",
    [
        (np.array([[0.0, 0.0], [1.0, 0.5]]), None),  # a numpy table is a table
        ("[[0,0]]", "drive.FDS = '[[0,0]]': expected a list"),
        ([[0.0, math.nan]], "two finite numbers"),
        ([[0.0, 0.1], [[1.0], 0.2]], "two finite numbers"),
    ],
)
def test_api_tables_are_checked(table, fragment):
    overrides = {"drive.mode": "excitation", "drive.FDS": table}
    if fragment is None:
        p = ef.with_overrides(ef.default_params(), overrides)
        assert p.drive.table("FDS") == ((0.0, 0.0), (1.0, 0.5))
        return
    with pytest.raises(ef.ParameterError) as info:
        ef.with_overrides(ef.default_params(), overrides)
    assert fragment in str(info.value), str(info.value)


@pytest.mark.parametrize("name, value", [("excitation_FDS", math.nan), ("stimulation_FDP", math.inf)])
def test_the_fmu_refuses_a_non_finite_muscle_input_and_the_step(name, value):
    from exufinger.cosim.instance import FmuCore
    from exufinger.cosim.variables import fmu_default_params

    core = FmuCore(fmu_default_params())
    core.set("drive", "excitation" if name.startswith("excitation") else "stimulation")
    core.exit_initialization_mode()
    with pytest.raises(ValueError, match="not finite"):
        core.set(name, value)
    with pytest.raises(ValueError, match="doStep refused"):
        core.do_step(0.0, 1e-3)
    core.set(name, 0.01)
    core.do_step(0.0, 1e-3)
    assert core.time == pytest.approx(1e-3)
