"""The stimulation scenarios (the paper's Fig. 8 protocol through the muscles): each runs the whole protocol and
shows what the paper reports qualitatively, with the tolerances of docs/MUSCLE.md."""

import numpy as np
import pytest
from helpers import PAPER_TENDONS, angles_deg, assert_documented

import exufinger as ef
from exufinger.model.passive import rest_posture_deg
from exufinger.simulation import scenarios
from exufinger.studies.reproduce import stimulation_measures

STIMULATION = scenarios.names("stimulation")


def test_the_groups_split_the_registry():
    assert set(STIMULATION) == {"fig8-stimulation", "fds-stimulation", "fdp-stimulation"}
    assert not set(STIMULATION) & set(scenarios.names("reproduction"))
    assert scenarios.names() == scenarios.names("reproduction") + STIMULATION + scenarios.names("extensor")
    assert scenarios.names("extensor") == ["flex-extend"]
    with pytest.raises(ValueError, match="known: reproduction, stimulation, extensor"):
        scenarios.names("muscles")


@pytest.mark.parametrize("name", STIMULATION)
def test_a_stimulation_run_flexes_and_returns_to_rest_inside_the_joint_ranges(name, run_cache):
    r = run_cache(name)
    p = r.params
    assert r.stop_reason == "t_end" and r.time[-1] == pytest.approx(7.0)
    start, end = r.angles_deg(0), r.angles_deg(-1)
    for j in ef.JOINTS:
        flexion = r[f"theta_{j}_deg"].max() - start[j]
        assert flexion > 5.0, (j, flexion)
        assert r[f"theta_{j}_deg"].max() < p.joint_limits.joint(j).flexion_deg - 1.0  # never at the joint end
        assert abs(end[j] - start[j]) < 1.0  # current back to 0: the relaxed posture again
    for tn in PAPER_TENDONS:
        stimulated = tn.lower() in name or name.startswith("fig8")
        assert (r[f"muscle_force_{tn}"].max() > 0.1) == stimulated
        assert r[f"activation_{tn}"].max() <= r[f"excitation_{tn}"].max() + 1e-12
        assert r[f"tension_{tn}"].min() >= -p.rope.regularization_force * (1 + 1e-9)


def test_fig8_shows_the_papers_qualitative_findings(run_cache):
    m = stimulation_measures(run_cache("fig8-stimulation"))
    # Fig. 8: "Resulting rotation of all three joints is concurrent"
    assert m["onset_spread_s"] <= 0.05, m
    # "Rate of change of DIP and PIP flexion is greater than that for MCP flexion"
    assert m["peak_rate_deg_s"]["DIP"] > m["peak_rate_deg_s"]["MCP"]
    assert m["peak_rate_deg_s"]["PIP"] > m["peak_rate_deg_s"]["MCP"]


def test_the_relaxed_start_is_the_rest_posture_of_the_passive_torques(run_cache):
    r = run_cache("fig8-stimulation")
    before = r.time < 0.7  # no current above the recruitment threshold yet
    for j in ef.JOINTS:
        assert np.ptp(r[f"theta_{j}_deg"][before]) < 1e-3  # (the slack ropes' regularisation force remains)
    start = r.angles_deg(0)
    assert np.allclose(list(start.values()), scenarios.rest_within_ranges(r.params), rtol=0, atol=1e-9)
    fiber = r["fiber_length_FDS"][0] / r.params.muscle["FDS"].optimal_fiber_length
    assert 1.0 < fiber < 1.6
    assert_documented(
        "MUSCLE.md",
        f"With the paper preset that posture is MCP {start['MCP']:.1f}, PIP {start['PIP']:.1f}, "
        f"DIP {start['DIP']:.1f} deg.",
        f"the model's relaxed PIP is at {start['PIP']:.0f} deg",
        f"at the paper's initial posture and at {fiber:.2f} at the relaxed one",
    )


def test_the_physiological_preset_rests_its_dip_at_the_extension_end():
    params = ef.scenario_params("fig8-stimulation", ef.default_params("physiological"))
    start = params.initial.angles_deg()
    free = rest_posture_deg(params.passive, ef.default_params("physiological").initial.angles_deg())
    end = params.joint_limits.joint("DIP").extension_deg
    assert free[2] < end and start[2] == end and list(start[:2]) == free[:2]
    assert_documented(
        "MUSCLE.md",
        f"With the physiological preset it is {start[0]:.1f}, {start[1]:.1f}, {end:g} deg: the DIP rests at its "
        f"extension end, not at {free[2]:.1f} deg.",
    )


def test_with_a_lower_saturation_the_protocol_reaches_every_joint_end_before_the_hold():
    """docs/MUSCLE.md, "Recruitment curve": 'With a saturation of 8 mA the finger reaches every joint end before
    the hold.' (at the default 20 mA it reaches none, test_a_stimulation_run_flexes_...)"""
    saturation = 8.0
    r = ef.simulate("fig8-stimulation", overrides={"stimulation.saturation_mA": saturation})
    hold = scenarios.FIG8_CURRENT_MA[1][0]  # the current reaches 2 mA and is held
    rising = r.time <= hold
    for j in ef.JOINTS:
        end = r.params.joint_limits.joint(j).flexion_deg
        assert r[f"theta_{j}_deg"][rising].max() > end - 0.5, j
    assert_documented(
        "MUSCLE.md", f"With a saturation of {saturation:g} mA the finger reaches every joint end before the hold."
    )


@pytest.mark.slow
def test_python_and_symbolic_user_functions_agree(run_cache):
    """docs/MUSCLE.md: 'The Python and symbolic runs of the stimulation scenarios agree within 2e-4 deg.'"""
    bound = 2e-4  # the page's, as it types it below
    for name in STIMULATION:
        symbolic = run_cache(name)
        assert symbolic.params.simulation.user_functions == "symbolic"
        python = ef.run_params(ef.with_overrides(symbolic.params, {"simulation.user_functions": "python"}))
        np.testing.assert_array_equal(python.time, symbolic.time)
        assert np.abs(angles_deg(python) - angles_deg(symbolic)).max() < bound, name
    assert_documented("MUSCLE.md", "the stimulation scenarios agree within 2e-4 deg")
