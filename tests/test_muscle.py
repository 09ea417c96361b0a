"""The muscle model (exufinger.model.muscle) against the published curve values, and the muscle drives of the
library: what each curve gives at its defining points, the activation dynamics, the recruitment curve, the
drive tables and their refusals."""

import math

import numpy as np
import pytest
from helpers import PAPER_TENDONS, assert_documented

import exufinger as ef
from exufinger.cosim.variables import FMU_NUMERICS
from exufinger.model import muscle as mu
from exufinger.params import ParameterError


# OpenSim DeGrooteFregly2016Muscle (De Groote et al. 2016 rescaled; docs/research/LITERATURE_NOTES.md section 5)
@pytest.mark.parametrize(
    "curve, x, published, tol",
    [
        (mu.active_force_length, 1.0, 1.0, 1e-6),  # f_L(1) = 1 (OpenSim's b11)
        (mu.force_velocity, 0.0, 1.0, 1e-6),  # isometric
        (mu.force_velocity, -1.0, 0.0, 1e-6),  # maximal shortening velocity
        (mu.force_velocity, 1.0, 1.7943, 1e-4),  # lengthening at v_max: the table's f_V(+1)
        (mu.passive_force_length, 0.2, 0.0, 1e-12),  # zero at the lower bound
        (mu.passive_force_length, 1.6, 1.0, 1e-12),  # F_max at strain e0 = 0.6
    ],
)
def test_curves_give_the_published_values(curve, x, published, tol):
    assert curve(x) == pytest.approx(published, abs=tol)


def test_active_force_length_peaks_at_optimal_length_and_falls_off_both_sides():
    lm = np.linspace(0.4, 1.8, 1401)
    f = np.array([mu.active_force_length(v) for v in lm])
    assert abs(lm[f.argmax()] - 1.0) < 0.05 and f.max() == pytest.approx(1.0, abs=5e-3)
    assert mu.active_force_length(0.5) < 0.3 and mu.active_force_length(1.6) < 0.3


def test_force_velocity_rises_monotonically_towards_an_eccentric_plateau():
    v = np.linspace(-1.0, 3.0, 401)
    f = np.array([mu.force_velocity(x) for x in v])
    assert np.all(np.diff(f) > 0)
    # De Groote's asinh curve flattens logarithmically: at v~ = +1 its slope is an eighth of the isometric one
    slope = np.gradient(f, v)
    assert slope[np.searchsorted(v, 1.0)] < slope[np.searchsorted(v, 0.0)] / 8
    assert 1.79 < mu.force_velocity(1.0) < mu.force_velocity(2.0) < 2.05
    assert_documented("MUSCLE.md", f"(f_V(+1) = {mu.force_velocity(1.0):.3f}, f_V(+2) = {mu.force_velocity(2.0):.3f})")


LAW = mu.Musculotendon(
    max_force=60.0,
    optimal_fiber_length=0.08,
    tendon_slack_length=0.27,
    pennation=0.0,
    max_velocity=10.0,
    passive_fiber=True,
)


def test_full_activation_at_optimal_length_isometric_gives_max_force():
    s = LAW.state(1.0, 0.27 + 0.08, 0.0)
    assert s.fiber_length == pytest.approx(0.08) and s.force == pytest.approx(
        60.0 * mu.passive_force_length(1.0) + 60.0
    )
    no_passive = mu.Musculotendon(60.0, 0.08, 0.27, 0.0, 10.0, passive_fiber=False)
    assert no_passive.state(1.0, 0.35, 0.0).force == pytest.approx(60.0, rel=1e-9)


def test_pennation_shares_the_force_and_the_length():
    pennate = mu.Musculotendon(60.0, 0.08, 0.27, math.radians(10.0), 10.0, passive_fiber=False)
    along = 0.08 * math.cos(math.radians(10.0))  # fibres at optimal length
    s = pennate.state(1.0, 0.27 + along, 0.0)
    assert s.fiber_length == pytest.approx(0.08, rel=1e-9)
    assert s.pennation == pytest.approx(math.radians(10.0), rel=1e-9)
    assert s.force == pytest.approx(60.0 * math.cos(math.radians(10.0)), rel=1e-9)


def test_no_force_without_activation_or_below_tendon_slack_length():
    no_passive = mu.Musculotendon(60.0, 0.08, 0.27, 0.1, 10.0, passive_fiber=False)
    assert no_passive.state(0.0, 0.36, 0.0).force == 0.0
    assert LAW.state(1.0, 0.26, 0.0).force == 0.0  # musculotendon shorter than its tendon: slack
    assert LAW.state(1.0, 0.35, -10.0 * 0.08).force == pytest.approx(60.0 * mu.passive_force_length(1.0), abs=1e-9)


def _trace(act: mu.Activation, excitation: float, t_end: float, dt: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    times, values = [act.t], [act.a]
    while act.t < t_end - 1e-12:
        act.advance(act.t + dt, excitation)
        times.append(act.t)
        values.append(act.a)
    return np.array(times), np.array(values)


def test_activation_rises_faster_than_it_falls_and_settles_at_the_excitation():
    t, a = _trace(mu.Activation(0.015, 0.060), 1.0, 0.3)
    rise = float(np.interp(0.5, a, t))
    assert a[-1] == pytest.approx(1.0, abs=1e-4)
    t, a = _trace(mu.Activation(0.015, 0.060, a0=1.0), 0.0, 0.5)
    half_down = float(np.interp(-0.5, -a, t))
    assert a[-1] < 1e-3 and half_down > 1.3 * rise
    assert_documented(
        "MUSCLE.md",
        f"a step 0 to 1 reaches a = 0.5 in {1e3 * rise:.1f} ms, and the step back to 0 takes {1e3 * half_down:.1f} ms",
    )
    _, a = _trace(mu.Activation(0.015, 0.060), 0.3, 1.0)
    assert a[-1] == pytest.approx(0.3, abs=1e-6)
    act = mu.Activation(0.015, 0.060)
    act.advance(0.002, 1.0)
    assert act.at(0.001) == pytest.approx(0.5 * act.a) and act.at(0.0) == 0.0 and act.at(1.0) == act.a


def test_activation_integration_matches_a_fine_reference():
    act = mu.Activation(0.015, 0.060)
    act.advance(0.1, lambda t: np.minimum(1.0, t / 0.05))  # a ramp to full excitation in 50 ms
    a, h = 0.0, 1e-6
    for k in range(100_000):  # explicit Euler at 1 us
        a += h * mu.activation_rate(min(1.0, k * h / 0.05), a, 0.015, 0.060)
    assert act.a == pytest.approx(a, abs=1e-5)


def test_sampled_excitations_integrate_as_the_array_function():
    """The drive's path (the excitations at Activation.excitation_times, a list) gives the activation of the
    array-function path bit for bit; a list of the wrong length is refused."""

    def ramp(t):
        return np.minimum(1.0, t / 0.05)

    by_array, by_list = mu.Activation(0.015, 0.060), mu.Activation(0.015, 0.060)
    for k in range(1, 80):
        t1 = k * 1.3e-3
        by_array.advance(t1, ramp)
        by_list.advance(t1, [float(ramp(np.float64(t))) for t in by_list.excitation_times(t1)])
        assert by_list.state() == by_array.state()
    with pytest.raises(ValueError, match="excitations for"):
        by_list.advance(by_list.t + 1e-3, [0.5, 0.5])


def test_fiber_damping_resists_lengthening_only():
    damped = mu.Musculotendon(60.0, 0.08, 0.27, 0.0, 10.0, fiber_damping=0.1)
    v = 0.5 * 10.0 * 0.08  # lengthening at half of v_max
    assert damped.force(0.0, 0.35, v) == pytest.approx(60.0 * 0.1 * 0.5)
    assert damped.force(0.0, 0.35, -v) == 0.0  # shortening: the force-velocity curve alone
    assert damped.force(0.5, 0.35, -v) == pytest.approx(30.0 * mu.force_velocity(-0.5))


def test_recruitment_curve_has_threshold_saturation_and_is_monotone():
    assert mu.recruitment(0.4, 0.5, 20.0) == 0.0
    assert mu.recruitment(25.0, 0.5, 20.0) == 1.0
    assert mu.recruitment(10.25, 0.5, 20.0) == pytest.approx(0.5)
    currents = np.linspace(0.0, 25.0, 501)
    u = [mu.recruitment(c, 0.5, 20.0) for c in currents]
    assert np.all(np.diff(u) >= 0)


def test_recruitment_of_a_number_is_the_array_form_element_for_element():
    """The scalar path (each sample's call) gives what the array path gives, nan and the infinities included."""
    currents = [-1.0, 0.0, 0.5, 0.77, 10.25, 20.0, 25.0, math.nan, math.inf, -math.inf, 3, np.float64(0.9)]
    array = mu.recruitment(np.array(currents, dtype=float), 0.5, 20.0)
    for c, expected in zip(currents, array):
        got = mu.recruitment(c, 0.5, 20.0)
        assert type(got) is float and (got == expected or (math.isnan(got) and math.isnan(expected))), c


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"drive.mode": "excitation", "drive.FDS": [[0.0, 0.0], [0.0, 0.5]]}, "drive.FDS[1]"),
        ({"drive.mode": "excitation", "drive.FDP": [[0.0, 0.0], [1.0, 1.5]]}, "drive.FDP[1]"),
        ({"drive.mode": "force", "drive.FDS": [[0.0, -1.0]]}, "drive.FDS[0]"),
        ({"drive.mode": "stimulation", "drive.FDS": [[-1.0, 1.0]]}, "drive.FDS[0]"),
        ({"drive.FDS": []}, "drive.FDS"),
        ({"drive.FDS": [[0.0, float("nan")]]}, "drive.FDS[0]"),
        ({"drive.FDS": [[0.0, 1.0, 2.0]]}, "drive.FDS[0]"),
        ({"drive.mode": "muscle"}, "drive.mode"),
        ({"stimulation.saturation_mA": 0.2}, "stimulation.saturation_mA"),
        ({"drive.mode": "excitation", "muscle.FDS.length_at_zero_posture": 0.2}, "muscle.FDS.length_at_zero_posture"),
        ({"muscle.FDP.fiber_damping": -0.1}, "muscle.FDP.fiber_damping"),
    ],
)
def test_bad_drive_parameters_name_the_field(overrides, field):
    with pytest.raises(ParameterError) as info:
        ef.with_overrides(ef.default_params(), overrides)
    assert any(p.startswith(field) for p in info.value.problems), info.value.problems


def test_the_length_drive_ignores_the_muscles(run_cache):
    r = run_cache("fig6-passive")
    for tn in PAPER_TENDONS:
        assert not r[f"muscle_force_{tn}"].any() and not r[f"activation_{tn}"].any()
        # the fibres shorten with the rope's proximal end (rigid tendon), at the prescribed speed
        assert np.allclose(np.diff(r[f"fiber_length_{tn}"]), np.diff(r[f"fiber_length_{tn}"])[0], rtol=0.05)
    # docs/MUSCLE.md ("Passive fibre force off by default"): stretched past l_opt at the paper's initial posture
    start = r["fiber_length_FDS"][0] / r.params.muscle["FDS"].optimal_fiber_length
    assert 1.0 < start < 1.6
    assert_documented("MUSCLE.md", f"the fibres of FDS start at l~ = {start:.2f} at the paper's initial posture")


def test_force_drive_tables_pull_the_ropes_with_the_commanded_tension():
    table = [[0.0, 0.0], [0.2, 1.0]]
    r = ef.simulate(
        "fig6-passive",
        overrides={"drive.mode": "force", "drive.FDS": table, "drive.FDP": table, "simulation.t_end": 0.3},
    )
    k = np.searchsorted(r.time, 0.25)
    for tn in PAPER_TENDONS:  # a taut rope on a small drive mass carries the commanded force
        assert r[f"tension_{tn}"][k] == pytest.approx(1.0, abs=0.05)


def test_excitation_drive_tension_is_the_muscle_force_and_activation_lags_excitation():
    table = [[0.0, 0.0], [0.05, 0.05]]
    r = ef.simulate(
        "fig6-passive",
        overrides={"drive.mode": "excitation", "drive.FDS": table, "drive.FDP": table, "simulation.t_end": 0.5},
    )
    for tn in PAPER_TENDONS:
        taut = r[f"tension_{tn}"] > 0.5  # (while the rope takes up its slack the drive mass still accelerates)
        assert taut.any()
        assert np.allclose(r[f"tension_{tn}"][taut], r[f"muscle_force_{tn}"][taut], rtol=0.02, atol=0.01)
        k = np.searchsorted(r.time, 0.03)
        assert 0.0 < r[f"activation_{tn}"][k] < r[f"excitation_{tn}"][k]
    assert r.stop_reason in ("stop_angle", "t_end")


def test_stimulation_drive_is_deterministic():
    from exufinger.simulation.runner import run_params, scenario_params

    params = ef.with_overrides(scenario_params("fdp-stimulation"), {"simulation.t_end": 1.5})
    a, b = run_params(params), run_params(params)
    for k in ("theta_PIP", "muscle_force_FDP", "activation_FDP"):
        assert np.array_equal(a[k], b[k])


def _after_a_contraction(**overrides) -> ef.Result:
    """Fig. 6's start with both muscles fully excited for 0.2 s, then relaxed, to 4 s (docs/MUSCLE.md, "Fibre
    damping on lengthening")."""
    pulse = [[0.0, 1.0], [0.2, 1.0], [0.21, 0.0]]
    return ef.simulate(
        "fig6-passive",
        overrides={
            "drive.mode": "excitation",
            "drive.FDS": pulse,
            "drive.FDP": pulse,
            "simulation.t_end": 4.0,
            "simulation.stop_angle_deg": 180.0,
            **overrides,
        },
    )


def _damping_force(r: ef.Result, tn: str) -> np.ndarray:
    """The fibre damping term beta F_max max(v~, 0) cos(alpha) [N] of ``tn``'s muscle force, per sample."""
    m = r.params.muscle[tn]
    lm, vm = r[f"fiber_length_{tn}"], r[f"fiber_velocity_{tn}"]
    height = m.optimal_fiber_length * math.sin(math.radians(m.pennation_deg))
    cos_a = np.sqrt(lm**2 - height**2) / lm
    v_n = vm / (m.max_contraction_velocity * m.optimal_fiber_length)
    return m.fiber_damping * m.max_isometric_force * np.maximum(v_n, 0.0) * cos_a


def test_a_relaxed_muscle_stays_with_the_finger_after_a_contraction():
    r = _after_a_contraction()
    for tn in PAPER_TENDONS:
        start, late = r[f"fiber_length_{tn}"][0], r[f"fiber_length_{tn}"][r.time >= 2.0]
        assert late.max() < 1.01 * start  # back at its relaxed length, not drifting away
        assert np.abs(r[f"fiber_velocity_{tn}"][r.time >= 3.0]).max() < 1e-4
    # the damping resists the extension, with a small fraction of F_max, and never exceeds the muscle force
    damping = {tn: _damping_force(r, tn) for tn in PAPER_TENDONS}
    for tn in PAPER_TENDONS:
        assert np.all(damping[tn] <= r[f"muscle_force_{tn}"] + 1e-9)
    strongest = max(PAPER_TENDONS, key=lambda tn: damping[tn].max())
    peak = damping[strongest].max()
    assert 0.0 < peak < 0.05 * r.params.muscle[strongest].max_isometric_force
    assert r.time[damping[strongest].argmax()] > 0.21  # after the contraction: while the finger extends
    assert_documented("MUSCLE.md", f"the damping resists with at most {peak:.1f} N ({strongest})")


def test_without_fibre_damping_a_relaxed_muscle_lengthens_without_bound():
    # with the FMU's numerics, for speed: the library's give the same length to 1e-5 m (0.25891 against 0.25890 m)
    undamped = {f"muscle.{tn}.fiber_damping": 0.0 for tn in PAPER_TENDONS}
    r = _after_a_contraction(**FMU_NUMERICS, **undamped)
    m = r.params.muscle["FDS"]
    length = r["fiber_length_FDS"]
    assert r.time[-1] == pytest.approx(4.0)
    assert length[-1] > 2.0 * length[0] and r["fiber_velocity_FDS"][-1] > 0.0  # still lengthening at 4 s
    assert_documented(
        "MUSCLE.md",
        f"(FDS: {length[-1]:.2f} m = {length[-1] / m.optimal_fiber_length:.1f} l_opt at {r.time[-1]:.0f} s,",
    )
