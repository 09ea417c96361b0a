"""Inputs that used to give a traceback, run with a silent default or fork without bound (catalogue of
the adversarial pass): each is refused in one line with exit 2 (CLI) or a ParameterError naming what is wrong
(API), and the accepted numpy scalars work like Python numbers."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import exufinger as ef


def cli(*args):
    proc = subprocess.run([sys.executable, "-m", "exufinger", *args], capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stdout, proc.stderr


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["run", ""], "unknown scenario ''; known: fig6-passive"),
        (["run", "fig6-passive", "--params", ""], "--params: empty path"),
        (["run", "fig6-passive", "--out", ""], "--out: empty path"),
        (
            ["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=0.03:0.04:100000000000"],
            "N = 100000000000 must be from 1 to 100000",
        ),
        (["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=0.03:0.04:true"], "N a whole number"),
        (
            [
                "sweep",
                "fig6-passive",
                "--grid",
                "tendon.FDS.speed=0.03:0.04:3000",
                "--grid",
                "tendon.FDP.speed=0.03:0.05:3000",
            ],
            "9000000 points (3000 x 3000), more than the 100000",
        ),
        (
            ["sweep", "fig6-passive", "--random", "tendon.FDS.speed=0.03:0.04", "--seed", "-1"],
            "--seed: -1: must be from 0",
        ),
        (
            ["sweep", "fig6-passive", "--random", "tendon.FDS.speed=0.03:0.04", "--samples", "0"],
            "--samples: 0: must be from 1",
        ),
        (
            ["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=0.03:0.04:2", "--workers", "0"],
            "--workers: 0: must be from 1",
        ),
        (["reproduce", "--workers", "0"], "--workers: 0: must be from 1"),
        (["calibrate", "--max-evals", "0"], "--max-evals: 0: must be from 1"),
        (["calibrate", "--prior-weight", "nan"], "--prior-weight: nan: must be a finite number"),
        (["calibrate", "--prior-weight", "-1"], "--prior-weight: -1: must be a finite number from 0"),
        (["animate", "fig6-passive", "--fps", "1e6"], "--fps: 1e6: must be a finite number from 1 to 240"),
        (["animate", "fig5-no-passive", "--slowdown", "1e6", "--out", "{tmp}/a.gif"], "frames (at most 20000)"),
        (["sweep", "fig6-passive", "--grid", "tendon.FDS.speed=0.03:0.04"], "got 2 ':'-separated parts"),
        (["run", "fig6-passive", "--set", "simulation.output_interval=0.1"], None),
    ],
)
def test_a_bad_command_line_is_refused_in_one_line(args, fragment, tmp_path):
    code, out, err = cli(*[a.replace("{tmp}", str(tmp_path)) for a in args])
    if fragment is None:  # a simulation that cannot give a meaningful result: exit 3
        assert code == 3 and "simulation error" in err, (code, err)
    else:
        assert code == 2 and fragment in err, (code, err)
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"overrides": "a=b"}, "overrides = 'a=b': expected a mapping of dotted keys"),
        ({"overrides": {5: 1}}, "overrides key 5: expected a dotted parameter name"),
        ({"params": [1, 2]}, "params = [1, 2]: expected exufinger.Params"),
        ({"params": {"segment": {}}}, "geometry: missing"),
        ({"overrides": {"tendon.FDS.speed": 10**5000}}, "tendon.FDS.speed = an integer of 5001 digits: not finite"),
        ({"overrides": {"simulation.stop_joint": 10**5000}}, "simulation.stop_joint = an integer of 5001 digits"),
        ({"overrides": {"initial.MCP_deg": [10**5000]}}, "initial.MCP_deg = a tuple too long to print: not a number"),
        (
            {"overrides": {"tendon.FDS.speed": 0.03}, "tendon__FDS__speed": 0.04},
            "tendon.FDS.speed: given both in overrides and as a keyword argument",
        ),
    ],
)
def test_bad_api_arguments_raise_a_parameter_error(kwargs, fragment):
    with pytest.raises(ef.ParameterError) as info:
        ef.simulate("fig6-passive", **kwargs)
    assert fragment in str(info.value), str(info.value)


def test_params_as_a_mapping_and_numpy_scalars_work():
    from exufinger.params import to_dict

    base = ef.default_params()
    assert ef.with_overrides(to_dict(base)) == base
    p = ef.with_overrides(
        base,
        {"initial.MCP_deg": np.int64(20), "tendon.FDS.speed": np.float64(0.03), "passive.enabled": np.bool_(False)},
    )
    assert (p.initial.MCP_deg, p.tendon["FDS"].speed, p.passive.enabled) == (20, 0.03, False)
    assert type(p.initial.MCP_deg) is int and type(p.passive.enabled) is bool
    assert ef.simulate("fig5-no-passive", params=to_dict(base)).t_stop == ef.simulate("fig5-no-passive").t_stop


def test_no_more_worker_processes_than_runs(monkeypatch):
    from exufinger.studies import reproduce

    seen = []
    real = reproduce.multiprocessing.Pool

    def recording(processes, **kw):
        seen.append(processes)
        return real(processes, **kw)

    monkeypatch.setattr(reproduce.multiprocessing, "Pool", recording)
    results = reproduce.run_all(None, [("fig5-no-passive", None), ("fig5-no-passive", None)], workers=1000)
    assert seen == [2] and len(results) == 2


@pytest.mark.parametrize(
    "content, fragment",
    [
        ("[" * 100000 + "]" * 100000, "malformed JSON (nested too deeply)"),
        (" " * (17 * 1024 * 1024), "more than 16384 KiB, not a parameter file"),
    ],
)
def test_a_parameter_file_that_is_too_deep_or_too_large_is_refused(tmp_path, content, fragment):
    f = tmp_path / "p.json"
    f.write_text(content)
    code, _, err = cli("params", "--params", str(f))
    assert code == 2 and fragment in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("special", ["/dev/zero", "fifo"])
def test_a_device_or_fifo_is_refused_at_once(tmp_path, special):
    import os

    if special == "fifo":
        special = str(tmp_path / "p.toml")
        os.mkfifo(special)  # no writer: opening it would block for ever
    elif not Path(special).exists():
        pytest.skip(f"no {special}")
    for args in (["params", "--params", special], ["fmu", "host", special], ["fmu", "check", special]):
        code, _, err = cli(*args)
        assert code == 2 and ("not a regular file" in err or "no such file" in err), (args, err)


def test_fmu_commands_name_a_file_or_folder_of_the_wrong_kind(tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("mine\n")
    code, _, err = cli("fmu", "build", "--out", notes)
    assert code == 2 and "an existing file that is no .fmu" in err and len(err.strip().splitlines()) == 1, err
    assert notes.read_text() == "mine\n"  # untouched
    code, _, err = cli("fmu", "check", tmp_path)
    assert code == 2 and "a folder, not an FMU file" in err and len(err.strip().splitlines()) == 1, err
