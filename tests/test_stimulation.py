"""The stimulation scenarios (the paper's Fig. 8 protocol through the muscles): each runs the whole protocol and
shows what the paper reports qualitatively, with the tolerances of docs/MUSCLE.md."""

import numpy as np
import pytest
from helpers import PAPER_TENDONS

import exufinger as ef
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
