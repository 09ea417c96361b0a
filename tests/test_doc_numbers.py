"""Numbers typed in docs/REPRODUCTION.md outside its generated blocks, and the records its and docs/POPULATION.md's
generated blocks come from (calibrations.json, population.json): each is recomputed with the command the page
names and compared with what is written, so that a change of the model that moves one fails here instead of
leaving the page stale."""

import re
from pathlib import Path

import pytest

import exufinger as ef
from exufinger.model.geometry import comparison
from exufinger.simulation import scenarios

REPRODUCTION = (Path(__file__).resolve().parents[1] / "docs" / "REPRODUCTION.md").read_text(encoding="utf-8")


def _final(overrides, scenario="fig6-passive"):
    """`exufinger run SCENARIO --set ...`: the net changes [deg] at the last sample, rounded as the page and
    `run` show them."""
    r = ef.simulate(scenario, overrides=overrides)
    return [f"{r.change_deg()[j]:.2f}" for j in ef.JOINTS]


def test_the_stiffness_evidence_is_what_the_commands_give():
    """'multiplying EA by 10 changes the Fig. 6 result by less than 0.2 deg (... MCP 43.50, PIP 73.11, DIP 63.10
    vs 43.49, 73.11, 63.08 deg; EA / 10: 43.46, 73.05, 62.85 deg)'."""
    default = _final({})
    stiff = _final({"rope.axial_stiffness": 2e6})
    soft = _final({"rope.axial_stiffness": 2e4})
    text = (
        f"MCP {stiff[0]}, PIP {stiff[1]}, DIP {stiff[2]} vs {default[0]}, {default[1]}, {default[2]} deg; "
        f"EA / 10: {soft[0]}, {soft[1]}, {soft[2]} deg"
    )
    assert text in " ".join(REPRODUCTION.split()), text


@pytest.mark.parametrize("damping, stiffness", [(60, 2e5), (60, 2e6), (600, 2e5), (600, 2e6), (6000, 2e6)])
def test_the_damping_table_is_what_the_commands_give(damping, stiffness):
    """The Fig. 5 rows of the rope-damping table (`exufinger run fig5-no-passive --json --numerics reference --set
    rope.axial_damping=DA --set rope.axial_stiffness=EA`): stop time and the three net changes."""
    r = ef.simulate(
        "fig5-no-passive",
        numerics="reference",
        overrides={"rope.axial_damping": damping, "rope.axial_stiffness": stiffness},
    )
    ch = r.change_deg()
    ea = f"{stiffness:.0e}".replace("e+0", "e")
    da = "**600 (default)**" if damping == 600 and stiffness == 2e5 else str(damping)
    row = f"| {da} | {ea} | {r.t_stop:.3f} | {ch['MCP']:.1f} / {ch['PIP']:.1f} / {ch['DIP']:.1f} |"
    assert row in REPRODUCTION, row


def test_the_geometric_mass_check_is_what_the_function_gives():
    """'gives masses 19.57 / 6.45 / 3.78 g ..., inertias 44.8 / 6.1 / 2.24 g cm^2 ... and centres of mass 24.1 /
    14.5 / 12.0 mm' (exufinger.model.geometry.comparison)."""
    rows = comparison(ef.default_params())
    text = " ".join(REPRODUCTION.split())
    masses = " / ".join(f"{r['mass_geometry_g']:.2f}" for r in rows)
    inertias = " / ".join(f"{r['inertia_geometry_gcm2']:.3g}" for r in rows)
    coms = " / ".join(f"{r['com_geometry_mm']:.1f}" for r in rows)
    assert f"masses {masses} g" in text and f"inertias {inertias} g cm^2" in text, (masses, inertias)
    assert re.search(rf"centres of mass {re.escape(coms)} mm", text), coms


def test_the_geometric_inertias_are_as_far_apart_as_the_page_says():
    """'the inertias (1.3 to 12.2 % apart)': the geometric against Table 1's."""
    apart = [
        abs(r["inertia_geometry_gcm2"] / r["inertia_table_gcm2"] - 1) * 100 for r in comparison(ef.default_params())
    ]
    assert f"the inertias ({min(apart):.1f} to {max(apart):.1f} % apart)" in " ".join(REPRODUCTION.split())


def test_the_earlier_stop_for_ea_times_10_at_da_60():
    """'At DA = 60 N s ... the run depends on EA (an earlier stop for EA x 10)'."""
    soft, stiff = (
        ef.simulate(
            "fig5-no-passive", numerics="reference", overrides={"rope.axial_damping": 60, "rope.axial_stiffness": ea}
        )
        for ea in (2e5, 2e6)
    )
    assert stiff.t_stop < soft.t_stop - 0.01


def test_a_tenfold_damping_at_the_default_stiffness_is_refused_at_once():
    """'DA = 6000 N s with EA = 2e5 N is outside the integrator's reach ...: the run is refused as unphysical in
    its first milliseconds'."""
    with pytest.raises(ef.SimulationError, match=r"t = 0\.00\d"):
        ef.simulate("fig5-no-passive", numerics="reference", overrides={"rope.axial_damping": 6000})


@pytest.mark.slow
def test_the_damped_runs_change_little_between_da_60_and_600(reference_cache):
    """'Fig. 6, 7 and the sensitivity runs change by less than 0.03 deg between DA = 60 and 600 N s' (at the
    interpolated stop, as the report gives them; on the reference numerics, as the damping table)."""
    names = ["fig6-passive", "fig7-no-proximal-pulleys"] + [n for n in scenarios.names() if n.startswith("sens-")]
    for name in names:
        t600, c600 = reference_cache(name).stop_crossing()
        t60, c60 = ef.simulate(name, numerics="reference", overrides={"rope.axial_damping": 60}).stop_crossing()
        assert max(abs(c600[j] - c60[j]) for j in ef.JOINTS) < 0.03, name


def test_the_static_torque_arguments_at_the_fig6_stop(run_cache):
    """'(at the Fig. 6 stop: DIP-PIP -10, PIP-MCP 23 deg)'."""
    a = run_cache("fig6-passive").angles_deg(-1)
    mcp, pip, dip = a["MCP"], a["PIP"], a["DIP"]
    assert f"DIP-PIP {dip - pip:.0f}, PIP-MCP {pip - mcp:.0f} deg" in " ".join(REPRODUCTION.split())


def test_the_roots_of_the_table_2_cubics():
    """'its stiffness has changed sign (past about 46 deg) and its torque has turned flexing (root at 76.3 deg)';
    'PIP: roots 6.6 and 76.3 deg; MCP: 13.4 deg'."""
    import numpy as np

    passive = ef.default_params().passive

    def real_roots_deg(c):
        return sorted(float(np.degrees(r.real)) for r in np.roots(c) if abs(r.imag) < 1e-12)

    pip = [r for r in real_roots_deg(passive.PIP.static) if r > 0]
    stiffness_sign = [r for r in real_roots_deg(np.polyder(passive.PIP.static)) if r > 0]
    (mcp,) = real_roots_deg(passive.MCP.static)
    text = " ".join(REPRODUCTION.split())
    assert f"(past about {stiffness_sign[0]:.0f} deg)" in text and f"(root at {pip[1]:.1f} deg)" in text
    assert f"PIP: roots {pip[0]:.1f} and {pip[1]:.1f} deg; MCP: {mcp:.1f} deg" in text


def test_the_anchor_study_of_the_no_pulley_row():
    """'with the anchor 2 / 5 / 10 cm proximal of the MCP the MCP change is 29.0 / 41.3 / 48.2 deg (Fig. 6:
    43.5 deg in all three ...)'."""
    anchors = (0.02, 0.05, 0.10)
    no_pulleys = [
        ef.simulate("no-pulleys", overrides={"routing.anchor_distance": a}).change_deg()["MCP"] for a in anchors
    ]
    fig6 = {
        f"{ef.simulate('fig6-passive', overrides={'routing.anchor_distance': a}).change_deg()['MCP']:.1f}"
        for a in anchors
    }
    assert len(fig6) == 1
    text = " ".join(REPRODUCTION.split())
    assert (
        f"the MCP change is {' / '.join(f'{v:.1f}' for v in no_pulleys)} deg (Fig. 6: {fig6.pop()} deg in all three"
        in text
    )


def test_the_relaxed_pip_of_the_stimulation_runs():
    """'the model's relaxed PIP is at 20 deg'."""
    from exufinger.simulation.scenarios import rest_within_ranges

    pip = rest_within_ranges(ef.default_params())[1]
    assert f"the model's relaxed PIP is at {pip:.0f} deg" in " ".join(REPRODUCTION.split())


# ----------------------------------------------------------------------------------------------
# docs/calibration/calibrations.json (python docs/calibrations.py), the source of the calibration blocks


def _docs_script(name):
    """The script docs/NAME.py as a module, and the record it wrote (its ``OUT``)."""
    import importlib.util
    import json

    spec = importlib.util.spec_from_file_location(name, Path(__file__).resolve().parents[1] / "docs" / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module, json.loads(module.OUT.read_text(encoding="utf-8"))


def _calibrations():
    return _docs_script("calibrations")


def test_the_calibration_record_covers_every_case_and_the_packaged_arms_are_its_fit():
    """The record holds each case of docs/calibrations.py with the fit it was run with, and the packaged arms are
    the Fig. 6 fit under the default reading to the 1 um they are written with ('--write-defaults ... rounded to
    1 um'), which is also what the fit resolves (xtol 1e-4 of the scaled arms: about 1 um). Equality after
    rounding would ask more: the kinematic tree moved FDP.MCP's fit by 0.4 um, from 12.41313 to 12.41353 mm."""
    calibrations, record = _calibrations()
    assert list(record) == list(calibrations.CASES)
    for name, case in calibrations.CASES.items():
        assert record[name]["overrides"] == case["overrides"], name
        assert record[name]["fit"] == list(calibrations.fitted_to(case)), name
    packaged = ef.default_params()
    for t, joints in record["relative, paper"]["arms_m"].items():
        for j, arm in joints.items():
            assert abs(packaged.tendon[t].moment_arm[j] - arm) <= 1e-6, (t, j, arm)


def test_the_recorded_calibrations_give_their_recorded_fig6_stop():
    """Each recorded fit, simulated again with the current model, stops where the record says (so the generated
    tables are current: a change of the model that moves them fails here until the record is regenerated)."""
    from exufinger.studies.calibrate import stop_state

    calibrations, record = _calibrations()
    for name, case in calibrations.CASES.items():
        params = calibrations.case_params(case, record[name]["arms_m"])
        for scenario, at_stop in record[name]["at_stop"].items():
            st = stop_state(ef.simulate(scenario, params=params))
            assert st.t == pytest.approx(at_stop["t"], abs=1e-4), (name, scenario)
            for j in ef.JOINTS:
                assert st.change_deg[j] == pytest.approx(at_stop["change_deg"][j], abs=0.01), (name, scenario, j)


@pytest.mark.slow
def test_the_recorded_predictions_are_what_the_model_gives():
    """The length-drive rows of each recorded calibration, run again (docs/calibrations.py ``predictions``)."""
    calibrations, record = _calibrations()
    for name, case in calibrations.CASES.items():
        rows = calibrations.predictions(calibrations.case_params(case, record[name]["arms_m"]))
        assert [r["pass"] for r in rows] == [r["pass"] for r in record[name]["rows"]], name
        for got, kept in zip(rows, record[name]["rows"]):
            if isinstance(kept["model"], float):
                assert got["model"] == pytest.approx(kept["model"], abs=0.01), (name, kept["quantity"])


def test_what_the_page_says_of_the_calibrations():
    """The claims docs/REPRODUCTION.md makes in words about the recorded calibrations: the paper reading passes
    more length-drive rows than the damping reading; under `own` arms end on a literature bound; the order costs
    Fig. 6 little (every Fig. 6 row still within tolerance); the Fig. 5 + Fig. 6 fit brings every fitted row
    within tolerance but passes fewer rows than the packaged fit."""
    from exufinger.studies.targets import PAPER_FIG5, PAPER_FIG6, TOLERANCE

    _, record = _calibrations()

    def passed(name):
        return sum(r["pass"] for r in record[name]["rows"])

    def within(at_stop, paper):
        return abs(at_stop["t"] - paper["t"]) <= TOLERANCE["time"] and all(
            abs(at_stop["change_deg"][j] - paper[j]) <= TOLERANCE["angle"] for j in ("DIP", "MCP")
        )

    assert passed("relative, paper") > passed("relative, damping")
    assert record["own, paper"]["at_bound"] and record["own, damping"]["at_bound"]
    assert not within(record["own, paper"]["at_stop"]["fig6-passive"], PAPER_FIG6)
    assert within(record["ordered"]["at_stop"]["fig6-passive"], PAPER_FIG6)
    assert all(record["ordered"]["order_constraints"].values())
    both = record["fig5 and fig6"]["at_stop"]
    assert within(both["fig6-passive"], PAPER_FIG6) and within(both["fig5-no-passive"], PAPER_FIG5)
    assert passed("fig5 and fig6") < passed("relative, paper")


# ----------------------------------------------------------------------------------------------
# docs/population/population.json (python docs/population.py), the source of docs/POPULATION.md's blocks


def _population():
    return _docs_script("population")


def test_the_population_record_is_the_sampler_s_population():
    """The record is the population docs/population.py names (n, seed, numerics), and its kept fingers
    are the sampler's fingers of that seed, value for value."""
    population, record = _population()
    example = population.example()
    assert (record["n"], record["seed"], record["stats"]["n"]) == (population.N, population.SEED, population.N)
    assert record["numerics"] == population.NUMERICS
    drawn = example.sample_fingers(record["n"], record["seed"])
    assert len(record["fingers"]) == population.KEPT
    for finger in record["fingers"]:
        assert finger["design"] == pytest.approx(drawn[finger["index"]], rel=1e-15), finger["index"]


def test_the_recorded_fingers_run_again_to_their_recorded_results():
    """The nominal finger and two recorded fingers, simulated again with the current model, stop where the
    record says (so a model change that moves the population fails here until the record is regenerated)."""
    population, record = _population()
    params = ef.with_numerics(ef.default_params(), record["numerics"])
    runs = [(record["nominal"], params)] + [(f, ef.with_overrides(params, f["design"])) for f in record["fingers"][:2]]
    for kept, p in runs:
        r = ef.simulate(record["scenario"], params=p)
        assert r.t_stop == pytest.approx(kept["t_stop"], abs=1e-4)
        for j in ef.JOINTS:
            assert r.change_deg()[j] == pytest.approx(kept["change_deg"][j], abs=0.01), j


def test_what_the_population_page_says():
    """docs/POPULATION.md's claims in words: no run failed; every finger flexes all three joints; the PIP's
    stop angle ends every run; the damping spread dominates (for the MCP and DIP the strongest correlation is a
    damping B, with more PIP damping more flexion and more MCP damping less); the length spreads barely matter
    (|r| below 0.2)."""
    _, record = _population()
    st = record["stats"]
    assert st["failed"] == 0 and sum(st["stopped_by"].values()) == st["n"]
    assert all(st[j]["min"] > 0 for j in ef.JOINTS)  # 'Every finger flexes all three joints'
    assert st["stopped_by"]["PIP"] == st["n"]  # '... before the PIP reaches 80 deg'
    corr = st["correlation"]
    for j in ("MCP", "DIP"):
        strongest = max(corr, key=lambda k: abs(corr[k][j]))
        assert strongest.endswith(".damping"), (j, strongest)
        assert corr["passive.PIP.damping"][j] > 0 > corr["passive.MCP.damping"][j], j
        assert all(abs(r[j]) < 0.2 for k, r in corr.items() if k.endswith(".length")), j
    page = (Path(__file__).resolve().parents[1] / "docs" / "POPULATION.md").read_text(encoding="utf-8")
    assert "The damping spread dominates." in page and "barely matter" in page
