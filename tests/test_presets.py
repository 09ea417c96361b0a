"""Parameter presets: 'paper' is the packaged paper defaults, 'physiological' differs from it in exactly the
cited keys of data/physiological.toml, and both are selectable from the API, every command with --set, and
the FMU build."""

import json
import subprocess
import sys
import tomllib
import zipfile
from importlib import resources

import numpy as np
import pytest
from helpers import force_steps

import exufinger as ef
from exufinger.cosim.tools import PARAMS_RESOURCE
from exufinger.cosim.variables import fmu_default_params
from exufinger.params import PRESETS, default_params, preset_dict, to_dict


def flat(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        out.update(flat(v, key + ".") if isinstance(v, dict) else {key: v})
    return out


def test_paper_is_the_packaged_defaults():
    assert default_params("paper") == default_params() == ef.default_params()


def test_physiological_differs_in_exactly_the_keys_of_its_file():
    overlay = tomllib.loads(resources.files("exufinger.data").joinpath(PRESETS["physiological"]).read_text())
    paper, phys = flat(to_dict(default_params("paper"))), flat(to_dict(default_params("physiological")))
    changed = {k for k in paper if paper[k] != phys[k]}
    assert changed <= set(flat(overlay)) and all(phys[k] == v for k, v in flat(overlay).items())
    assert {"passive.static_argument", "tendon.FDS.moment_arm.MCP", "tendon.FDP.moment_arm.PIP"} <= changed


def test_physiological_moment_arms_are_in_anatomical_order():
    arms = default_params("physiological").tendon
    assert arms["FDP"].moment_arm["PIP"] > arms["FDS"].moment_arm["PIP"]  # FDP runs palmar to FDS at the PIP
    assert arms["FDS"].moment_arm["MCP"] > arms["FDP"].moment_arm["MCP"]  # FDS the more palmar at the MCP


def test_an_unknown_preset_names_the_known_ones():
    with pytest.raises(ef.ParameterError, match=r"preset = 'anatomical': unknown \(known: paper, physiological\)"):
        preset_dict("anatomical")
    with pytest.raises(ef.ParameterError, match="give one of them"):
        ef.simulate("fig5-no-passive", params=ef.default_params(), preset="paper")


def test_simulate_takes_a_preset():
    r = ef.simulate("fig5-no-passive", preset="physiological")
    assert r.params.passive.static_argument == "own"


@pytest.mark.parametrize("preset, dip_flexes", [("paper", True), ("physiological", False)])
def test_fds_alone_flexes_the_dip_only_in_the_paper_preset(preset, dip_flexes):
    """1 N on FDS, FDP slack (force drive, 1.5 s): FDS does not cross the DIP. In the paper preset the
    'relative' reading of eq. (1) still flexes it (12.8 deg measured); in the physiological one it does not."""
    out = force_steps(fmu_default_params(preset), 1500, lambda t: {"FDS": 1.0, "FDP": 0.0})
    dip_change = out[-1, 2] - out[0, 2]
    assert (dip_change > 10.0) if dip_flexes else (dip_change < 0.5), dip_change
    assert np.all(out[:, 4] <= 1e-9 + 0.0) or out[-1, 4] < 1e-6  # FDP stays slack


def cli(*args, cwd=None):
    proc = subprocess.run([sys.executable, "-m", "exufinger", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd)  # fmt: skip
    return proc.returncode, proc.stdout, proc.stderr


def test_every_command_with_set_takes_a_preset():
    from exufinger.cli.app import build_parser

    parser = build_parser()
    for argv in (["run", "x"], ["params"], ["reproduce"], ["calibrate"], ["sweep", "x"], ["moment-arms"],
                 ["fmu", "build"], ["animate", "x"], ["render", "x"]):  # fmt: skip
        assert parser.parse_args([*argv, "--preset", "physiological"]).preset == "physiological", argv


def test_params_and_run_on_the_physiological_preset():
    code, out, err = cli("params", "--preset", "physiological", "--json")
    assert code == 0, err
    assert json.loads(out)["params"]["passive"]["static_argument"] == "own"
    code, out, err = cli("run", "fig5-no-passive", "--preset", "physiological", "--json")
    assert code == 0 and json.loads(out)["scenario"] == "fig5-no-passive", err
    code, _, err = cli("run", "fig5-no-passive", "--preset", "physiological", "--params", "p.toml")
    assert code == 2 and "give one of them" in err and len(err.strip().splitlines()) == 1


def test_fmu_build_packs_the_preset(tmp_path):
    code, _, err = cli("fmu", "build", "--preset", "physiological", "--out", str(tmp_path / "f.fmu"))
    assert code == 0, err
    with zipfile.ZipFile(tmp_path / "f.fmu") as z:
        name = next(n for n in z.namelist() if n.endswith(PARAMS_RESOURCE))
        packed = tomllib.loads(z.read(name).decode())
    assert packed["passive"]["static_argument"] == "own"
    assert packed["simulation"]["user_functions"] == "symbolic"  # the FMU's numerics on top of the preset


def test_what_the_docs_say_the_physiological_preset_costs():
    """docs/PARAMS.md: Table 2's DIP static torque is zero at -13.4 deg; about 4 N of FDP before the DIP
    flexes from 7 deg; the Fig. 6 run flexes the DIP less than with the paper preset."""
    p = default_params("physiological")
    roots = [np.degrees(r.real) for r in np.roots(p.passive.DIP.static) if abs(r.imag) < 1e-12]
    assert roots == pytest.approx([-13.4], abs=0.05)
    needed = -np.polyval(p.passive.DIP.static, np.radians(7.0)) / p.tendon["FDP"].moment_arm["DIP"]
    assert 3.5 < needed < 4.5
    phys, paper = ef.simulate("fig6-passive", preset="physiological"), ef.simulate("fig6-passive")
    assert phys.change_deg()["DIP"] < paper.change_deg()["DIP"] - 20.0
