"""Every registered scenario runs to its stop rule; tendon mechanics are physically sound."""

import numpy as np
import pytest
from helpers import PAPER_TENDONS

import exufinger as ef
from exufinger.simulation import scenarios


def test_unknown_scenario_lists_known_ones():
    with pytest.raises(ef.UnknownScenario) as info:
        ef.simulate("fig99")
    assert "fig6-passive" in str(info.value) and "fig99" in str(info.value)


@pytest.mark.parametrize("given", [ef.default_params(), 6, None])
def test_a_scenario_that_is_no_name_is_named_by_its_type_not_printed_whole(given):
    with pytest.raises(ef.UnknownScenario) as info:
        ef.simulate(given)
    text = str(info.value)
    assert f"expected a scenario name, got a {type(given).__name__}" in text and "fig6-passive" in text
    assert len(text) < 400 and ("params=" in text) == isinstance(given, ef.Params)


@pytest.mark.parametrize("name", scenarios.names("reproduction"))
def test_scenario_reaches_stop_rule(name, run_cache):
    r = run_cache(name)
    p = r.params
    assert r.stop_reason == "stop_angle", r.summary()
    assert r.t_stop < p.simulation.t_end
    watched = ef.JOINTS if p.simulation.stop_joint == "any" else [p.simulation.stop_joint]
    final = r.angles_deg(-1)
    assert max(final[j] for j in watched) >= p.simulation.stop_angle_deg
    # the sample before the last had not reached it: the stop is the first crossing
    before = r.angles_deg(-2)
    assert max(before[j] for j in watched) < p.simulation.stop_angle_deg
    assert r.angles_deg(0) == pytest.approx(dict(zip(ef.JOINTS, p.initial.angles_deg())), abs=1e-9)


@pytest.mark.parametrize("name", scenarios.names("reproduction"))
def test_tension_never_negative_beyond_regularisation(name, run_cache):
    r = run_cache(name)
    reg = r.params.rope.regularization_force
    for t in PAPER_TENDONS:
        assert r[f"tension_{t}"].min() >= -reg * (1 + 1e-9)


@pytest.mark.parametrize("name", ["fig6-passive", "fig5-no-passive", "fig7-no-proximal-pulleys"])
def test_taut_rope_follows_prescribed_shortening(name, run_cache):
    """Taut for 20 ms or more (the take-up creep has time constant DA/EA = 3 ms): excursion = shortening -
    slack up to the rope's elastic stretch T*L/EA (+1 um); a slack rope is longer than its path."""
    r = run_cache(name)
    p = r.params
    settle = int(round(0.020 / p.simulation.output_interval))
    for t in PAPER_TENDONS:
        taut = r[f"tension_{t}"] > 1e-3
        settled = np.array([taut[max(0, k - settle) : k + 1].all() and k >= settle for k in range(len(taut))])
        gap = r[f"shortening_{t}"] - p.tendon.get(t).slack - r[f"excursion_{t}"]
        stretch = r[f"tension_{t}"] * r[f"path_length_{t}"] / p.rope.axial_stiffness
        assert settled.sum() >= 20  # fig5 (ropes slack and taut again without passive torque): 70 FDS, 251 FDP
        assert np.all(np.abs(gap[settled] - stretch[settled]) < 1e-6), np.abs(gap[settled] - stretch[settled]).max()
        slack = r[f"tension_{t}"] <= 0
        assert np.all(gap[slack] <= 1e-7)


def test_results_are_deterministic():
    a = ef.simulate("fig6-passive", simulation__t_end=0.2)
    b = ef.simulate("fig6-passive", simulation__t_end=0.2)
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def test_overrides_reach_the_model():
    fast = ef.simulate("fig6-passive", overrides={"tendon.FDS.speed": 0.05, "tendon.FDP.speed": 0.06})
    slow = ef.simulate("fig6-passive")
    assert fast.t_stop < slow.t_stop
    assert fast.params.tendon["FDS"].speed == 0.05


def test_no_pulleys_1x_lets_fdp_go_slack(run_cache):
    r = run_cache("no-pulleys-1x")
    assert r["slack_FDP"][len(r.time) // 2 :].mean() > 0.5
