"""The command line: exit codes, JSON output, files written, one-line errors."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

import exufinger as ef
from exufinger.cli.app import main

ROOT = Path(__file__).resolve().parents[1]


def run_cli(*args):
    proc = subprocess.run([sys.executable, "-m", "exufinger", *args], capture_output=True, text=True, timeout=300)
    return proc.returncode, proc.stdout, proc.stderr


def test_list_json(capsys):
    assert main(["list", "--json"]) == 0
    items = json.loads(capsys.readouterr().out)
    assert "fig6-passive" in [i["name"] for i in items]


def test_run_json_summary_and_files(tmp_path, capsys):
    assert main(["run", "fig5-no-passive", "--json", "--out", str(tmp_path)]) == 0
    s = json.loads(capsys.readouterr().out)
    assert set(s) == {
        "scenario",
        "t_stop",
        "stop_reason",
        "initial_deg",
        "final_deg",
        "change_deg",
        "stop_crossing",
        "max_tension_N",
    }
    assert set(s["final_deg"]) == {"MCP", "PIP", "DIP"} and set(s["max_tension_N"]) == {"FDS", "FDP"}
    header = (tmp_path / "fig5-no-passive.csv").read_text().splitlines()[0]
    assert header.startswith("time [s],") and "theta_PIP_deg [deg]" in header and "tension_FDS [N]" in header
    assert json.loads((tmp_path / "fig5-no-passive.json").read_text()) == s


def test_run_prints_the_report_numbers_beside_the_last_sample(capsys):
    """`run` stops at the first sample past the stop angle; the reproduction report interpolates the crossing.
    Both are printed, and the interpolated one is the committed report's (Fig. 6: 0.623 s, MCP 43.43 deg)."""
    report = {
        r["quantity"]: r["model"]
        for r in json.loads((ROOT / "docs" / "reproduction" / "reproduction.json").read_text())["rows"]
        if r["scenario"] == "fig6-passive"
    }
    assert main(["run", "fig6-passive", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    cross = s["stop_crossing"]
    assert cross["t"] <= s["t_stop"] and s["t_stop"] - cross["t"] < 1e-3 + 1e-9  # within one output sample
    assert cross["t"] == pytest.approx(report["time at stop"], abs=5e-4)
    for j in ("MCP", "DIP"):
        assert cross["change_deg"][j] == pytest.approx(report[f"net change {j}"], abs=0.005)
    assert main(["run", "fig6-passive"]) == 0
    text = capsys.readouterr().out
    assert "the last sample" in text and "interpolated crossing of the stop angle" in text


def test_slack_rope_tension_and_zero_changes_are_never_printed_negative(capsys):
    # no-pulleys: FDS stays slack the whole run (its largest force is the -1e-5 N of regularization)
    assert ef.simulate("no-pulleys")["tension_FDS"].max() < 0.0
    assert main(["run", "no-pulleys"]) == 0
    out = capsys.readouterr().out
    assert "FDS 0.000 N" in out and "-0.0" not in out, out
    # flex-extend ends with the DIP resting at its extension end: a change of -0.0 deg
    assert main(["run", "flex-extend"]) == 0
    out = capsys.readouterr().out
    assert "change   +0.00 deg" in out and "-0.00" not in out, out


def test_params_json_has_paths(capsys):
    assert main(["params", "fig7-no-proximal-pulleys", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["params"]["routing"]["pulleys"]["proximal"] is False
    kinds = [e["kind"] for e in out["tendon_paths"]["FDP"]]
    assert kinds[0] == "anchor" and kinds[-1] == "insertion"
    assert all(e["segment"] != "proximal" for e in out["tendon_paths"]["FDP"])


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["run", "fig6-passive", "--set", "tendon.FDS.speed=-1"], "tendon.FDS.speed = -1: out of range"),
        (["run", "fig6-passive", "--set", "tendon.FDS.sped=1"], "tendon.FDS.sped: unknown key"),
        (["run", "fig6-passive", "--set", "novalue"], "expected KEY=VALUE"),
        (["run", "fig99"], "unknown scenario 'fig99'"),
    ],
)
def test_bad_input_one_line_nonzero_no_traceback(args, fragment):
    code, out, err = run_cli(*args)
    assert code == 2
    assert fragment in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_version_and_help_read_as_written():
    import exufinger

    code, out, _ = run_cli("--version")
    assert code == 0 and out == f"exufinger {exufinger.__version__}\n"
    code, out, _ = run_cli("--help")
    assert code == 0 and "FDP 20 % faster" in out and "%%" not in out
    for command in (["list"], ["fmu"]):
        code, out, _ = run_cli(*command, "--help")
        lines = [line for line in out.splitlines() if line.strip()]
        assert code == 0 and not lines[1].startswith(("positional", "options")), out  # a description follows usage


@pytest.mark.parametrize(
    "args, command",
    [
        (["run", "fig6-passive", "--sett", "x=1"], "exufinger run"),
        (["fmu", "build", "--outt", "x.fmu"], "exufinger fmu build"),
    ],
)
def test_an_unknown_option_points_to_its_commands_help(args, command):
    code, _, err = run_cli(*args)
    assert code == 2 and err.startswith(f"{command}: error: unrecognized arguments: {args[-2]}")
    assert err.rstrip().endswith(f"(see {command} --help)") and len(err.strip().splitlines()) == 1


def _subcommand_parsers(parser, prefix=()):
    import argparse

    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield (*prefix, name), sub
                yield from _subcommand_parsers(sub, (*prefix, name))


def test_every_help_text_reads_as_plain_text():
    """No reST roles or literals, no doubled percent signs, and a description for every subcommand."""
    from exufinger.cli.app import build_parser

    parser = build_parser()
    texts = {("exufinger",): parser.format_help()}
    for path, sub in _subcommand_parsers(parser):
        assert sub.description, f"`exufinger {' '.join(path)} --help` has no description"
        texts[path] = sub.format_help()
    for path, text in texts.items():
        for bad in ("``", ":data:", ":func:", ":class:", "%%"):
            assert bad not in text, (path, bad)


def test_reproduce_labels_each_run_by_what_it_varies():
    from exufinger.studies.reproduce import ambiguity_jobs, job_label

    labels = [job_label(name, ov) for name, ov in ambiguity_jobs()]
    assert len(set(labels)) == len(labels) == 4
    assert labels[0] == "fig6-passive [static_argument=relative, history_sign=paper]"
    assert job_label("fig5-no-passive", None) == "fig5-no-passive"


@pytest.mark.parametrize(
    "script, args, expect",
    [("examples/custom_exudyn.py", [], "t_stop"), ("examples/population.py", ["3", "1"], '"n": 3')],
)
def test_examples_run_as_scripts(script, args, expect, tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / script), *args], cwd=tmp_path, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert proc.returncode == 0 and expect in proc.stdout, proc.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []  # nothing written to the working directory


@pytest.mark.slow
def test_the_closed_loop_example_runs_as_a_script(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "examples/closed_loop/closed_loop.py")], cwd=tmp_path,
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0 and "final PIP: fmpy" in proc.stdout, proc.stderr[-2000:]
    assert list(tmp_path.iterdir()) == []
