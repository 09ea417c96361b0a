"""Bad input and simulation faults: every one gives a clear one-line answer, a non-zero exit and no
traceback, and nothing already written is damaged. Property-based over the CLI ``--set`` values."""

import contextlib
import dataclasses
import io
import json
import math
import os
import subprocess
import sys

import pytest
from helpers import hyperextension_limit_deg
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import exufinger as ef
from exufinger.cli.app import main
from exufinger.params import ParameterError, to_dict, to_toml, with_overrides
from exufinger.simulation.files import write_atomic

PROPERTY = settings(max_examples=60, deadline=None, database=None, suppress_health_check=[HealthCheck.too_slow])
"""Modest example counts keep the file well under a minute; no example database in the working directory."""


def _range_fields():
    """(dotted key, (lo, hi), lo_open, unit) of every numeric parameter, moment arms included."""
    out = []

    def walk(obj, path):
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            key = f"{path}.{f.name}" if path else f.name
            if dataclasses.is_dataclass(v):
                walk(v, key)
            elif isinstance(v, dict) and v and all(dataclasses.is_dataclass(e) for e in v.values()):
                for name, e in v.items():  # the named tables: tendons, muscles
                    walk(e, f"{key}.{name}")
            elif "range" in f.metadata and f.name != "moment_arm":
                out.append((key, f.metadata["range"], bool(f.metadata.get("lo_open")), f.metadata["unit"]))

    params = ef.default_params()
    walk(params, "")
    for tendon, t in params.tendon.items():
        out += [(f"tendon.{tendon}.moment_arm.{j}", (0.001, 0.03), False, "m") for j in t.crossed()]
    return out


RANGE_FIELDS = _range_fields()
RANGES = {key: (rng, lo_open) for key, rng, lo_open, _ in RANGE_FIELDS}


def _allowed(rng, lo_open, unit):
    return f"allowed {'(' if lo_open else '['}{rng[0]:g}, {rng[1]:g}] {unit}"


def cli(*args):
    """main() in-process: (exit code, stdout, stderr); argparse usage errors count by their exit code."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


def assert_one_line_error(code, err, expected_code=2):
    assert code == expected_code, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert err.startswith("exufinger")


def test_every_numeric_field_is_covered():
    keys = {k for k, *_ in RANGE_FIELDS}
    assert {
        "segment.proximal.length",
        "segment.distal.inertia",
        "tendon.FDS.speed",
        "tendon.FDP.slack",
        "rope.axial_stiffness",
        "initial.PIP_deg",
        "simulation.stop_angle_deg",
        "simulation.step",
        "tendon.FDP.moment_arm.DIP",
        "passive.MCP.damping",
    } <= keys
    assert len(keys) > 40


@pytest.mark.parametrize("key, rng, lo_open, unit", RANGE_FIELDS, ids=[f[0] for f in RANGE_FIELDS])
def test_bad_numbers_name_the_field_and_range(key, rng, lo_open, unit):
    lo, hi = rng
    allowed = _allowed(rng, lo_open, unit)
    bad = {
        math.nan: "not finite",
        math.inf: "not finite",
        -math.inf: "not finite",
        10**400: "not finite",
        "fast": "not a number",
        True: "not a number",
        (1.0, 2.0): "not a number",
        "": "not a number",
        lo - abs(lo) - 1.0: "out of range",
        2.0 * hi + 1.0: "out of range",
    }
    if lo_open:
        bad[lo] = "out of range"
    for value, what in bad.items():
        with pytest.raises(ParameterError) as info:
            with_overrides(ef.default_params(), {key: list(value) if isinstance(value, tuple) else value})
        lines = [p for p in info.value.problems if p.startswith(f"{key} = ")]
        assert lines and what in lines[0] and allowed in lines[0], (value, info.value.problems)


def test_a_table_where_a_number_belongs_is_refused():
    with pytest.raises(ParameterError, match=r"tendon\.FDS\.speed = \{'a': 1\}: not a number"):
        with_overrides(ef.default_params(), {"tendon.FDS.speed": {"a": 1}})
    with pytest.raises(ParameterError) as info:
        with_overrides(ef.default_params(), {"tendon.FDS.moment_arm": 0.01})
    assert info.value.problems == [
        "tendon.FDS.moment_arm = 0.01: expected the joints it crosses, from the MCP on (MCP, MCP and PIP, "
        "MCP and PIP and DIP)"
    ]


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("passive.enabled", 1, "passive.enabled = 1: expected true or false"),
        ("routing.pulleys.middle", "no", "routing.pulleys.middle = 'no': expected true or false"),
        ("simulation.stop_joint", "TIP", "simulation.stop_joint = 'TIP': not one of any, MCP, PIP, DIP"),
        ("simulation.user_functions", 3, "not one of python, symbolic"),
        ("passive.PIP.static", [1, 2, 3], "passive.PIP.static = [1, 2, 3]: expected a list of 4 numbers"),
        ("passive.PIP.stiffness", [1, math.nan, 3], "passive.PIP.stiffness[1] = nan: not a finite number"),
        ("passive.DIP.static", [1, 2, 3, 10**400], "passive.DIP.static[3]"),
        ("citation", 3, "citation = 3: expected a string"),
        ("simulation.output_interval", 1.0, "must not exceed simulation.t_end"),
        ("segment.middle.com", 0.05, "segment.middle.com = 0.05: out of range (allowed [0, length=0.031] m)"),
    ],
)
def test_other_bad_values(key, value, fragment):
    overrides = {key: value}
    if key == "simulation.output_interval":
        overrides["simulation.t_end"] = 0.5
    if key == "segment.middle.com":
        overrides["segment.middle.length"] = 0.031
    with pytest.raises(ParameterError) as info:
        with_overrides(ef.default_params(), overrides)
    assert any(fragment in p for p in info.value.problems), info.value.problems
    assert len(info.value.problems) == 1, info.value.problems  # one problem, reported once


# ----------------------------------------------------------------------------------------------
# property-based: CLI --set


def _toml(v):
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    return str(v)


@st.composite
def invalid_number(draw):
    key = draw(st.sampled_from(sorted(RANGES)))
    (lo, hi), lo_open = RANGES[key]
    outside = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True).filter(lambda v: not lo <= v <= hi or (lo_open and v == lo)),
        st.integers().filter(lambda v: not lo <= v <= hi or (lo_open and v == lo)),
        st.sampled_from(["true", "false", "[1, 2]", "{x = 1}", "'0.01'", "abc", "1e999", "0.01 m"]),
    )
    value = draw(outside)
    return key, value if isinstance(value, str) else _toml(value)


@PROPERTY
@given(invalid_number())
def test_property_every_invalid_set_value_exits_2_naming_the_key(case):
    key, text = case
    code, out, err = cli("params", "--set", f"{key}={text}")
    assert_one_line_error(code, err)
    assert f"{key} = " in err and "allowed" in err, err
    assert out == ""


def _leaf_keys(node, prefix=""):
    keys = []
    for k, v in node.items():
        key = f"{prefix}{k}"
        keys += _leaf_keys(v, key + ".") if isinstance(v, dict) else [key]
    return keys


ALL_KEYS = _leaf_keys(to_dict(ef.default_params()))


@PROPERTY
@given(st.sampled_from(ALL_KEYS), st.text(max_size=24))
def test_property_any_set_text_never_crashes(key, text):
    """Whatever the value text, `params --set` prints the parameters (exit 0) or one error line (exit 2)."""
    code, out, err = cli("params", "--set", f"{key}={text}")
    if code == 0:
        assert err == "" and json.loads(out)["schema"] == "exufinger-params/1"
    else:
        assert_one_line_error(code, err)


INDEPENDENT = [
    "tendon.FDS.speed",
    "tendon.FDP.slack",
    "passive.PIP.damping",
    "passive.MCP.scale",
    "rope.axial_damping",
    "initial.DIP_deg",
    "simulation.stop_angle_deg",
    "simulation.spectral_radius",
    "geometry.density",
    "segment.distal.mass",
    "segment.proximal.inertia",
    "tendon.FDS.moment_arm.PIP",
]


@PROPERTY
@given(st.sampled_from(INDEPENDENT), st.floats(0.0, 1.0))
def test_property_valid_set_values_reach_the_parameters(key, frac):
    (lo, hi), lo_open = RANGES[key]
    value = lo + frac * (hi - lo)
    if lo_open and value == lo:
        value = hi
    # an initial angle is independent of the rest only without the joint ranges (they must contain it)
    limits = ["--set", "joint_limits.enabled=false"] if key.startswith("initial.") else []
    code, out, err = cli("params", "--set", f"{key}={value!r}", *limits)
    assert code == 0, err
    node = json.loads(out)["params"]
    for part in key.split("."):
        node = node[part]
    assert node == value


# ----------------------------------------------------------------------------------------------
# files, names, output directories


def test_unknown_scenario_and_keys(tmp_path):
    code, _, err = cli("run", "fig99")
    assert_one_line_error(code, err)
    assert "unknown scenario 'fig99'; known: fig6-passive" in err
    code, _, err = cli("params", "--set", "tendon.FDQ.speed=0.03")
    assert_one_line_error(code, err)
    assert "tendon.FDQ: unknown key (known: FDS, FDP)" in err
    code, _, err = cli("params", "--set", "tendon.FDS.speed.x=1")
    assert_one_line_error(code, err)
    code, _, err = cli("params", "--set", "tendon.FDS.speed=0.02\nsimulation.t_end=0.1")
    assert_one_line_error(code, err)
    assert "not a number" in err
    code, _, err = cli("frobnicate")
    assert_one_line_error(code, err)
    assert "invalid choice: 'frobnicate'" in err


@pytest.mark.parametrize(
    "name, content, fragment",
    [
        ("bad.toml", "[segment\nlength = ", "malformed TOML"),
        ("bad.json", '{"segment": ', "malformed JSON"),
        ("list.json", "[1, 2]", "parameters: expected a table"),
        ("binary.toml", b"\xff\xfe\x00[x", "not UTF-8 text"),
        ("nan.json", None, "tendon.FDS.speed = nan: not finite"),
        ("partial.toml", "[geometry]\ndensity = 1100.0\n", "segment: missing"),
        ("extra.toml", None, "rope.colour: unknown key"),
    ],
)
def test_malformed_parameter_files(tmp_path, name, content, fragment):
    f = tmp_path / name
    if name == "nan.json":
        data = to_dict(ef.default_params())
        data["tendon"]["FDS"]["speed"] = math.nan
        f.write_text(json.dumps(data))  # JSON's NaN literal
    elif name == "extra.toml":
        f.write_text(to_toml(ef.default_params()) + "\n[rope.colour]\nr = 1\n")
    elif isinstance(content, bytes):
        f.write_bytes(content)
    else:
        f.write_text(content)
    code, _, err = cli("run", "fig6-passive", "--params", str(f))
    assert_one_line_error(code, err)
    assert fragment in err
    code, _, err = cli("params", "--params", str(tmp_path))  # a directory
    assert_one_line_error(code, err)
    assert "not a regular file" in err


def test_unwritable_output_directory_writes_nothing(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("keep")
    code, _, err = cli("run", "fig6-passive", "--out", str(blocker / "out"))
    assert_one_line_error(code, err)
    assert f"output directory {blocker / 'out'}: not writable" in err
    assert blocker.read_text() == "keep" and sorted(os.listdir(tmp_path)) == ["file"]


def test_write_atomic_keeps_the_old_file_when_the_move_fails(tmp_path, monkeypatch):
    target = tmp_path / "r.csv"
    write_atomic(target, "old\n")

    def broken_replace(src, dst):
        raise OSError(28, "No space left on device", str(dst))

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError):
        write_atomic(target, "new\n")
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["r.csv"]


def test_os_errors_while_writing_are_one_line(tmp_path, monkeypatch):
    def broken_replace(src, dst):
        raise OSError(28, "No space left on device", str(dst))

    monkeypatch.setattr(os, "replace", broken_replace)
    code, _, err = cli(
        "run",
        "fig6-passive",
        "--out",
        str(tmp_path),
        "--set",
        "simulation.t_end=0.05",
        "--set",
        "tendon.FDS.speed=0.3",
        "--set",
        "tendon.FDP.speed=0.3",
    )
    assert_one_line_error(code, err)
    assert "No space left on device" in err and "fig6-passive.csv" in err
    assert os.listdir(tmp_path) == []  # the temporary file is gone too


# ----------------------------------------------------------------------------------------------
# simulation faults


def test_initial_posture_outside_the_routing_range():
    p = ef.scenario_params("fig6-passive")
    start = hyperextension_limit_deg(p, "PIP") - 5.0  # beyond the joint's range too: without the limits
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate("fig6-passive", initial__PIP_deg=start, joint_limits__enabled=False)
    e = info.value
    assert e.time == 0.0 and e.where.endswith("/PIP") and "initial.PIP_deg" in str(e) and "PIP sheave" in str(e)
    assert e.partial is None and "\n" not in str(e)


def test_hyperextension_during_a_run_stops_with_the_joint_and_a_partial_result():
    """Without passive torques the MCP extends a few degrees first (Fig. 5): started just inside the
    routing's range, it leaves it during the run."""
    p = ef.scenario_params("fig5-no-passive")
    limit = hyperextension_limit_deg(p, "MCP")
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate("fig5-no-passive", initial__MCP_deg=limit + 2.0)
    e = info.value
    assert e.where.endswith("/MCP") and "MCP sheave" in str(e) and "hyperextension" in str(e)
    assert 0.0 < e.time < 0.25 and f"t = {e.time:.4f} s" in str(e)
    part = e.partial
    assert part.stop_reason == "error" and 0 < part.t_stop < e.time
    assert part["theta_MCP_deg"][-1] < limit + 2.0  # it was extending


def test_ropes_that_never_become_taut():
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate("fig6-passive", tendon__FDS__speed=0.0, tendon__FDP__speed=0.0, simulation__t_end=0.2)
    e = info.value
    assert e.where == "FDS,FDP" and "no tendon became taut" in str(e) and "simulation.t_end = 0.2 s" in str(e)
    assert "FDP (slack 0.3 mm, shortening speed 0 m/s)" in str(e)
    assert e.time == pytest.approx(0.2)
    assert e.partial.t_stop == pytest.approx(0.2) and e.partial["tension_FDS"].max() <= 0.0


def test_one_slack_rope_in_a_run_cut_short_is_a_result():
    r = ef.simulate("fig6-passive", tendon__FDP__speed=0.0, simulation__t_end=0.3)
    assert r.stop_reason == "t_end" and r["tension_FDP"].max() <= 0.0 < r["tension_FDS"].max()


def test_solver_failure_reports_time_and_last_state():
    """An absurdly stiff rope with fixed 5 ms steps (reference numerics): Exudyn's own exception becomes a
    SimulationError."""
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate(
            "fig6-passive",
            numerics="reference",
            rope__axial_stiffness=1e9,
            simulation__step=0.005,
            simulation__output_interval=0.01,
        )
    e = info.value
    msg = str(e)
    assert "solver did not converge between t = " in msg and "last sample at t = " in msg
    assert "tension FDS" in msg and "\n" not in msg and e.time is not None
    assert e.partial is not None and e.partial.stop_reason == "error"


def test_cli_simulation_error_exit_3_writes_partial_and_keeps_earlier_results(tmp_path):
    earlier = tmp_path / "fig6-passive.csv"
    earlier.write_text("an earlier result\n")
    code, _, err = cli(
        "run",
        "fig6-passive",
        "--out",
        str(tmp_path),
        "--set",
        "tendon.FDP.speed=0",
        "--set",
        "tendon.FDS.speed=0",
        "--set",
        "simulation.t_end=0.2",
    )
    assert_one_line_error(code, err, expected_code=3)
    partial = tmp_path / "fig6-passive.partial.csv"
    assert "no tendon became taut" in err and f"partial result written to {partial}" in err
    assert partial.read_text().startswith("time [s],") and len(partial.read_text().splitlines()) > 100
    assert earlier.read_text() == "an earlier result\n"
    assert sorted(os.listdir(tmp_path)) == ["fig6-passive.csv", "fig6-passive.partial.csv"]


def test_cli_as_a_process_no_traceback(tmp_path):
    """The real entry point (`python -m exufinger`): plug-in commands' errors are one line too."""
    proc = subprocess.run(
        [sys.executable, "-m", "exufinger", "animate", "fig6-passive", "--out", str(tmp_path / "x.avi")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert_one_line_error(proc.returncode, proc.stderr)
    assert "unsupported animation format" in proc.stderr
