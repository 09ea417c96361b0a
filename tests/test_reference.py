"""The Exudyn model against the independent reference of tests/reference (joint coordinates, scipy, and
nothing but the JSON of `exufinger params SCENARIO --json`); the reference's own equations against
kinematics; the model's moment arms against the reference and the literature.

Measured numbers are printed (run with -s) and asserted as docs/VERIFICATION.md types them. To check
candidate defaults, set EXUFINGER_VERIFY_SET="KEY=VALUE ..." (applied to every exported scenario; the page's
numbers are then not compared).
"""

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
import reference
from helpers import PAPER_TENDONS, assert_documented, sci

import exufinger as ef
from exufinger.params import from_dict
from exufinger.simulation import scenarios

CANDIDATE = os.environ.get("EXUFINGER_VERIFY_SET", "").split()
"""Overrides applied to every export (none by default: the packaged defaults are verified)."""
AGREEMENT = json.loads(
    (Path(__file__).resolve().parents[1] / "docs" / "verification" / "reference_agreement.json").read_text()
)
"""The committed measurement of docs/verification/measure.py, which docs/VERIFICATION.md's table shows."""

FAST = ("fig6-passive", "fig5-no-passive", "fig7-no-proximal-pulleys")
"""Scenarios compared in the default (fast) run; the others are marked slow."""

TOLERANCE_DEG = 0.5
"""Largest joint-angle difference over the whole run [deg] allowed between Exudyn and the reference."""
PASSIVE_TOLERANCE_DEG = 0.05
"""Tighter bound where passive torques are on (measured at most 0.002 deg; docs/VERIFICATION.md)."""


def documented(*texts: str) -> None:
    """``texts`` are in docs/VERIFICATION.md, as measured with the packaged defaults (not for candidates)."""
    if not CANDIDATE:
        assert_documented("VERIFICATION.md", *texts)


def below(x: float, digits: int) -> str:
    """``x`` to ``digits`` decimals, or "<5e-5" (for 4 digits) where that would print as zero."""
    return f"{x:.{digits}f}" if x >= 0.5 * 10.0**-digits else f"<5e-{digits + 1}"


def with_slow_marks(names):
    return [pytest.param(n, marks=() if n in FAST else pytest.mark.slow) for n in names]


@pytest.fixture(scope="module")
def export():
    cache: dict[str, dict] = {}

    def get(name: str) -> dict:
        if name not in cache:
            cache[name] = reference.load_export(name, CANDIDATE)
        return cache[name]

    return get


@pytest.fixture(scope="module")
def runs(export):
    """(reference result, Exudyn result) of a scenario, both from the same exported parameters."""
    cache: dict[str, tuple] = {}

    def get(name: str):
        if name not in cache:
            data = export(name)
            cache[name] = (reference.simulate(data), ef.run_params(from_dict(data["params"]), name))
        return cache[name]

    return get


@pytest.mark.parametrize("name", with_slow_marks(scenarios.names("reproduction")))
def test_joint_angles_agree_with_reference(name, runs):
    ref, res = runs(name)
    diff = reference.angle_difference_deg(ref, res)
    worst = diff.max(axis=0)
    passive = res.params.passive.enabled
    tol = PASSIVE_TOLERANCE_DEG if passive else TOLERANCE_DEG
    print(
        f"\n{name}: max |reference - Exudyn| MCP {worst[0]:.5f}, PIP {worst[1]:.5f}, DIP {worst[2]:.5f} deg; "
        f"stop {ref.t_stop:.3f} s (reference) vs {res.t_stop:.3f} s (Exudyn)"
    )
    assert ref.stop_reason == res.stop_reason
    assert abs(ref.t_stop - res.t_stop) <= res.params.simulation.output_interval + 1e-9
    if not CANDIDATE:  # the committed measurement (docs/verification) still holds
        committed = AGREEMENT["scenarios"][name]
        assert ref.t_stop == pytest.approx(committed["t_stop_reference"], abs=1e-6)
        assert res.t_stop == pytest.approx(committed["t_stop_exufinger"], abs=1e-6)
        for j, w in zip(ef.JOINTS, worst):
            assert abs(w - committed["max_difference_deg"][j]) < 1e-4, (
                f"{name} {j}: {w:.6f} deg, docs/verification/reference_agreement.json says "
                f"{committed['max_difference_deg'][j]}: rerun python docs/verification/measure.py"
            )
    k = int(np.argmax(diff.max(axis=1)))
    assert worst.max() < tol, (
        f"{name}: joint angles differ by {worst.max():.4f} deg (tolerance {tol} deg) at t = {ref.time[k]:.3f} s: "
        f"reference {np.round(ref.theta_deg[k], 3)}, Exudyn {np.round(ref.theta_deg[k] - diff[k], 3)} (|diff| "
        f"{np.round(diff[k], 4)}); see docs/VERIFICATION.md for the step-size study"
    )


@pytest.mark.parametrize(
    "overrides",
    [["passive.static_argument=own"], ["passive.history_sign=damping"], ["simulation.user_functions=symbolic"]],
)
def test_other_readings_and_symbolic_functions_agree_with_reference(overrides):
    """The other readings of eq. (1), and the exudyn.symbolic implementation of the passive torques."""
    data = reference.load_export("fig6-passive", CANDIDATE + overrides)
    ref, res = reference.simulate(data), ef.run_params(from_dict(data["params"]), "fig6-passive")
    worst = reference.angle_difference_deg(ref, res).max()
    print(f"\nfig6-passive {' '.join(overrides)}: max |reference - Exudyn| {worst:.5f} deg")
    assert ref.stop_reason == res.stop_reason
    assert worst < PASSIVE_TOLERANCE_DEG
    documented(f"| fig6 with `{' '.join(overrides)}` | {worst:.5f} deg |")


@pytest.mark.parametrize("name", ["fig6-passive", "fig7-no-proximal-pulleys"])
def test_tensions_and_path_lengths_agree_with_reference(name, runs):
    ref, res = runs(name)
    n = min(len(ref.time), len(res.time))
    lengths, tensions = [], []
    for t in PAPER_TENDONS:
        dl = np.abs(ref.path_length[t][:n] - res[f"path_length_{t}"][:n]).max()
        # after the rope has taken up its slack (the take-up itself is a 1 ms transient)
        taut = res[f"tension_{t}"][:n] > 0.05 * res[f"tension_{t}"].max()
        first = int(np.argmax(taut))
        later = np.arange(n) >= first + 5
        df = np.abs(ref.tension[t][:n] - res[f"tension_{t}"][:n])[later].max()
        print(
            f"\n{name} {t}: max |dL| {dl * 1e6:.3f} um, max |dF| after take-up {df:.4f} N "
            f"(max tension {res[f'tension_{t}'].max():.3f} N)"
        )
        assert dl < 2e-6
        assert df < 0.02 * res[f"tension_{t}"].max() + 1e-3
        lengths.append(f"{dl * 1e6:.3f}")
        tensions.append(below(df, 4))
    documented(
        f"| path length, {name} (FDS, FDP) | {', '.join(lengths)} um |",
        f"| tension from 5 samples after the take-up, {name} (FDS, FDP) | {', '.join(tensions)} N |",
    )


def test_exudyn_converges_to_reference_as_step_halves(export, runs):
    """Whatever difference remains is Exudyn's time-discretisation error: halving its step shrinks it."""
    from exufinger.params import with_overrides

    ref, res = runs("fig5-no-passive")  # no passive torque: the run most sensitive to the rope take-up
    params = from_dict(export("fig5-no-passive")["params"])
    half = ef.run_params(with_overrides(params, {"simulation.step": params.simulation.step / 2}))
    errors = [reference.angle_difference_deg(ref, res).max(), reference.angle_difference_deg(ref, half).max()]
    print(
        f"\nfig5-no-passive: max |reference - Exudyn| {errors[0]:.4f} deg at the default step, "
        f"{errors[1]:.4f} deg at half of it"
    )
    if errors[0] > 0.01:
        assert errors[1] < 0.6 * errors[0]
    else:
        assert errors[1] < 0.01
    documented(
        f"| fig5: Exudyn at the default step / at half of it, vs the reference | {below(errors[0], 4)} / "
        f"{below(errors[1], 4)} deg |"
    )


# ------------------------------------------------------------------------------------------------
# the geometry the reference uses is the one Exudyn uses


def test_path_length_and_rate_match_exudyn_along_runs(export):
    """Reference L(theta) and dL/dt = dL/dtheta . omega against the reeving system's Distance and
    VelocityLocal outputs at states of Exudyn runs (sheaves, bowstringing spans, straight ropes)."""
    import exudyn as exu

    worst_l = worst_v = 0.0
    for name in ("fig6-passive", "fig7-no-proximal-pulleys", "no-pulleys"):
        data = export(name)
        params = from_dict(data["params"])
        model = ef.build_model(params)
        stepper = ef.Stepper(model)
        for k in range(1, 11):
            stepper.advance(0.05 * k)
            theta, omega = model.joint_state()
            for t in PAPER_TENDONS:
                L, grad = reference.path_geometry(data, t, theta)
                rate = float(model.mbs.GetObjectOutput(model.ropes[t], exu.OutputVariableType.VelocityLocal))
                worst_l = max(worst_l, abs(L - model.rope_length(t)))
                worst_v = max(worst_v, abs(grad @ omega - rate))
        stepper.finalize()
        assert math.degrees(model.joint_state()[0][1]) > 40  # the check covered a wide range of postures
    print(f"\npath length: max |reference - Exudyn| {worst_l:.2e} m, rate {worst_v:.2e} m/s")
    assert worst_l < 1e-10  # rounding error: the page says only that it is below this bound
    assert worst_v < 1e-7  # Exudyn's own velocity-level constraint drift is of this order
    documented(f"| dL/dt vs Exudyn `VelocityLocal` at the same states | {sci(worst_v, 1)} m/s |")


def test_length_gradient_includes_the_arcs(export):
    """dL/dtheta from the contact points' motion equals the finite difference of the full length (spans
    plus wrap arcs): the arc rate needs no separate term, as in Exudyn's dL/dt."""
    rng = np.random.default_rng(1)
    for name in ("fig6-passive", "fig7-no-proximal-pulleys"):
        data = export(name)
        for _ in range(20):
            theta = np.radians(rng.uniform([0, 0, 0], [70, 80, 70]))
            for t in PAPER_TENDONS:
                _, grad = reference.path_geometry(data, t, theta)
                fd = np.zeros(3)
                for i in range(3):
                    e = np.zeros(3)
                    e[i] = 1e-6
                    fd[i] = (
                        reference.path_geometry(data, t, theta + e)[0] - reference.path_geometry(data, t, theta - e)[0]
                    ) / 2e-6
                assert np.allclose(grad, fd, atol=1e-8, rtol=0), (name, t, np.degrees(theta), grad, fd)


def test_reference_mass_matrix_and_velocity_terms_from_kinematics(export):
    """M and the centripetal terms against finite differences of the centre-of-mass positions."""
    data = export("fig6-passive")
    chain = reference.Chain(data)

    def coms(theta):
        frames = reference.segment_frames(data, theta)
        return [
            frames[k + 1][0] + chain.com[k] * np.array([math.cos(frames[k + 1][1]), math.sin(frames[k + 1][1])])
            for k in range(3)
        ]

    theta, omega = np.radians([20.0, 45.0, 30.0]), np.array([2.0, -3.0, 5.0])
    eps = 1e-6
    J = np.zeros((3, 2, 3))
    for i in range(3):
        e = np.zeros(3)
        e[i] = eps
        J[:, :, i] = (np.array(coms(theta + e)) - np.array(coms(theta - e))) / (2 * eps)
    h = 1e-4  # second directional derivative along omega: J' omega
    g = (np.array(coms(theta + h * omega)) - 2 * np.array(coms(theta)) + np.array(coms(theta - h * omega))) / h**2
    a = np.tril(-np.ones((3, 3)))  # d phi_k / d theta_i
    M_fd = sum(chain.mass[k] * J[k].T @ J[k] + chain.inertia[k] * np.outer(a[k], a[k]) for k in range(3))
    bias_fd = sum(chain.mass[k] * J[k].T @ g[k] for k in range(3))
    M, bias = chain.mass_matrix_and_bias(theta, omega)
    assert np.allclose(M, M_fd, rtol=1e-7, atol=0)
    assert np.allclose(bias, bias_fd, rtol=1e-5, atol=1e-12)


def test_reference_is_converged_in_its_tolerances(export, runs):
    """The reference's own integration error is negligible: 100 times tighter tolerances change nothing."""
    ref, _ = runs("fig5-no-passive")
    tight = reference.simulate(export("fig5-no-passive"), rtol=1e-10, atol=1e-12)
    n = min(len(ref.time), len(tight.time))
    change = np.abs(ref.theta_deg[:n] - tight.theta_deg[:n]).max()
    print(f"\nreference fig5-no-passive, rtol 1e-8 -> 1e-10: max change {change:.1e} deg")
    assert change < 1e-4
    assert change < 1e-5  # what the page says: the value itself is integrator noise and moves between machines
    documented("instead of 1e-8, 1e-10 | below 1e-5 deg")


def test_reference_conserves_energy():
    """The reference alone: no passive torque, undamped ropes at fixed length, the finger thrown into
    extension against them; kinetic plus rope strain energy stays constant."""
    from scipy.integrate import solve_ivp

    data = reference.load_export(
        "fig5-no-passive",
        [
            "rope.axial_damping=0",
            "tendon.FDS.speed=0",
            "tendon.FDP.speed=0",
            "tendon.FDS.slack=0",
            "tendon.FDP.slack=0",
        ],
    )
    finger = reference.Finger(data)

    def energy(y):
        V = sum(
            finger.rope.strain_energy(reference.path_geometry(data, t, y[:3])[0], finger.rest_length(t, 0.0))
            for t in ("FDS", "FDP")
        )
        return finger.chain.kinetic_energy(y[:3], y[3:]) + V, V

    y0 = np.concatenate([finger.theta0, [-1.0, -2.0, -3.0]])
    sol = solve_ivp(
        finger.rhs, (0.0, 0.05), y0, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=np.linspace(0, 0.05, 501)
    )
    E = np.array([energy(y) for y in sol.y.T])
    E0 = E[0, 0]
    drift = np.abs(E[:, 0] - E0).max() / E0
    print(
        f"\nreference energy: E0 {E0:.4e} J, rope energy up to {E[:, 1].max() / E0:.0%} of it, "
        f"relative drift {drift:.1e}"
    )
    assert E[:, 1].max() > 0.2 * E0  # the ropes were really stretched
    assert drift < 1e-6
    assert drift < 1e-9  # the page's bound (the value itself moves between machines)
    assert_documented(
        "VERIFICATION.md",
        f"drift below 1e-9 of E0 = {sci(E0, 3)} J (integrator noise), rope energy up to "
        f"{100 * E[:, 1].max() / E0:.0f} % of E0",
    )


# ------------------------------------------------------------------------------------------------
# moment arms


@pytest.mark.parametrize("name", ["fig6-passive", "fig7-no-proximal-pulleys", "no-pulleys"])
def test_moment_arms_match_reference_geometry(name, export):
    from exufinger.studies.moment_arms import PathLengths, moment_arms

    data = export(name)
    params = from_dict(data["params"])
    lengths = PathLengths(params)
    angles = np.radians(np.linspace(0.0, 80.0, 9))
    theta0 = np.radians(params.initial.angles_deg())
    for tendon in PAPER_TENDONS:
        for k, joint in enumerate(ef.JOINTS):
            arms = moment_arms(params, tendon, joint, angles, lengths=lengths)
            expected = []
            for a in angles:
                theta = theta0.copy()
                theta[k] = a
                expected.append(reference.moment_arm(data, tendon, theta)[k])
            assert np.allclose(arms, expected, atol=1e-7, rtol=0), (tendon, joint, arms, expected)


def test_moment_arms_with_all_pulleys_are_the_joint_radii():
    """With every sheave present the arm is the parameter's joint radius over the whole range."""
    from exufinger.studies.moment_arms import table

    params = ef.default_params()
    data = table(params)
    for tendon, t in params.tendon.items():
        for joint in t.crossed():
            arms = np.array(data["moment_arm_mm"][tendon][joint])
            assert np.allclose(arms, 1e3 * params.tendon.get(tendon).moment_arm[joint], atol=1e-5)


def test_calibrated_moment_arms_are_anatomical():
    """The packaged (calibrated) model stays inside the literature range of every arm (sources in
    exufinger.studies.targets.LITERATURE); its arms are the model column of docs/VERIFICATION.md's table."""
    from exufinger.studies.moment_arms import table

    check = table(ef.default_params())["check"]
    for tendon, joints in check.items():
        for joint, c in joints.items():
            print(f"\n{tendon} {joint}: {c['min_mm']:.2f}-{c['max_mm']:.2f} mm, bounds {c['bounds_mm']} mm")
            assert c["inside"], (tendon, joint, c)
            arm = f"{c['min_mm']:.2f}" if f"{c['min_mm']:.2f}" == f"{c['max_mm']:.2f}" else arm_range(c)
            assert_documented("VERIFICATION.md", f"| {tendon} {joint} | {arm} |")


def arm_range(check: dict) -> str:
    """A moment-arm range [mm] as `exufinger moment-arms` prints it."""
    return f"{check['min_mm']:.2f}-{check['max_mm']:.2f}"


def test_literature_table_covers_every_crossed_joint_with_the_published_ranges():
    """data/targets.toml: one entry per crossed joint of the physiological preset's tendons, three sources
    each for the flexors and the ranges [mm] the calibration of the packaged defaults was bounded by (Ketchum
    1978, An 1979, MyoHand); two model sources for the extensor (Holzbaur 2005, MyoHand)."""
    from exufinger.studies.targets import LITERATURE, bounds

    tendons = ef.default_params("physiological").tendon
    assert set(LITERATURE) == {(name, j) for name, t in tendons.items() for j in t.crossed()}
    expected_mm = {
        ("FDS", "MCP"): (8.7, 13.6),
        ("FDS", "PIP"): (4.8, 8.3),
        ("FDP", "MCP"): (7.6, 14.3),
        ("FDP", "PIP"): (6.9, 10.4),
        ("FDP", "DIP"): (4.4, 6.5),
        ("EDC", "MCP"): (4.1, 9.28),
        ("EDC", "PIP"): (2.63, 6.45),
        ("EDC", "DIP"): (1.94, 3.57),
    }
    for key, values in LITERATURE.items():
        assert len(values) == (2 if key[0] == "EDC" else 3), (key, values)
        assert all(0 < v.low <= v.high < 0.03 for v in values), (key, values)
        assert tuple(1e3 * b for b in bounds(*key)) == pytest.approx(expected_mm[key], abs=1e-9)


def test_moment_arms_command(tmp_path, capsys):
    """`exufinger moment-arms` with and without a scenario; the bowstringing arms without pulleys."""
    from exufinger.cli.app import main
    from exufinger.studies.moment_arms import table

    assert main(["moment-arms", "fig7-no-proximal-pulleys", "--json", "--out", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["moment_arm_mm"]) == {"FDS", "FDP"} and set(out["moment_arm_mm"]["FDP"]) == {"MCP", "PIP", "DIP"}
    assert len(out["moment_arm_mm"]["FDS"]["PIP"]) == len(out["angles_deg"])
    # without the proximal phalanx's pulleys the ropes bowstring over the PIP: a longer, varying arm
    pip = np.array(out["moment_arm_mm"]["FDS"]["PIP"])
    assert pip.max() > 1e3 * ef.default_params().tendon["FDS"].moment_arm["PIP"] and np.ptp(pip) > 1.0
    c = out["check"]["FDS"]["PIP"]
    assert c["inside"] is (c["bounds_mm"][0] - 1e-6 <= c["min_mm"] and c["max_mm"] <= c["bounds_mm"][1] + 1e-6)
    no_pulleys = table(ef.scenario_params("no-pulleys"))["check"]
    assert_documented(
        "VERIFICATION.md",
        f"`exufinger moment-arms fig7-no-proximal-pulleys`: FDS PIP {arm_range(c)} mm, "
        f"FDP PIP {arm_range(out['check']['FDP']['PIP'])} mm",
        f"`exufinger moment-arms no-pulleys`: FDP MCP {arm_range(no_pulleys['FDP']['MCP'])} mm",
    )
    png = tmp_path / "moment_arms_fig7-no-proximal-pulleys.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    saved = json.loads((tmp_path / "moment_arms_fig7-no-proximal-pulleys.json").read_text())
    assert saved["moment_arm_mm"] == out["moment_arm_mm"]
    assert main(["moment-arms"]) == 0
    assert "FDP DIP" in capsys.readouterr().out
