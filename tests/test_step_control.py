"""Step control and Jacobian reuse of exufinger.simulation.stepper.Stepper, the FMU's numerics built on them, and the
routing monitor's interval check that keeps the per-step fault checks cheap."""

import math

import numpy as np
import pytest
from helpers import angles_deg, assert_documented, force_steps, on_reference
from hypothesis import given, settings
from hypothesis import strategies as st

import exufinger as ef
from exufinger.cosim.engine import FingerCoSim
from exufinger.cosim.variables import FMU_NUMERICS, fmu_default_params
from exufinger.model import routing
from exufinger.model.ropes import rope_model_problems
from exufinger.simulation import scenarios

ADAPTIVE = on_reference({"simulation.step_control": "adaptive"})
"""Adaptive steps, everything else as in the reference numerics (the runs they are compared with)."""
SCENARIOS = scenarios.names("reproduction")


def fmu_numerics(name: str) -> dict:
    """All of exufinger.cosim.variables.FMU_NUMERICS (symbolic, adaptive, Newton 1e-5, moment-arm ropes), with the
    reeving ropes where pulleys are removed."""
    numerics = dict(FMU_NUMERICS)
    if rope_model_problems(ef.scenario_params(name, overrides=numerics)):
        numerics["simulation.rope_model"] = "reeving"
    return numerics


@pytest.fixture(scope="module")
def adaptive_runs():
    return {name: ef.simulate(name, overrides=ADAPTIVE) for name in SCENARIOS}


@pytest.fixture(scope="module")
def fmu_runs():
    return {name: ef.simulate(name, overrides=fmu_numerics(name)) for name in SCENARIOS}


def assert_follows(name: str, runs: dict, reference_cache, what: str) -> None:
    """``runs[name]`` stops on the reference run's sample and its joint angles agree on every sample to 0.05 deg;
    docs/VERIFICATION.md says (``what``) by how much on Fig. 5 and at most on the other scenarios."""
    library = reference_cache(name)
    assert runs[name].stop_reason == library.stop_reason
    np.testing.assert_array_equal(runs[name].time, library.time)
    deviation = {n: np.abs(angles_deg(r) - angles_deg(reference_cache(n))).max() for n, r in runs.items()}
    assert deviation[name] < 0.05
    others = max(d for n, d in deviation.items() if n != "fig5-no-passive")
    assert_documented(
        "VERIFICATION.md",
        f"{what} within {deviation['fig5-no-passive']:.2g} deg on Fig. 5 and at most {others:.2g} deg on the others",
    )


@pytest.mark.parametrize("name", SCENARIOS)
def test_adaptive_steps_follow_the_fixed_step_run(name, adaptive_runs, reference_cache):
    """Adaptive steps (at simulation.step_tolerance = 1e-6 rad) against the fixed 0.1 ms steps."""
    assert_follows(name, adaptive_runs, reference_cache, "its joint angles")


@pytest.mark.parametrize("name", SCENARIOS)
def test_fmu_numerics_follow_the_reference_run(name, fmu_runs, reference_cache):
    """The FMU's numerics (fmu_numerics) against the reference numerics."""
    assert_follows(name, fmu_runs, reference_cache, "the joint angles are")


def chunked_steps(params, n_chunks, dt=1e-3):
    """Steps per chunk of ``dt`` [s] of a Stepper on ``params`` (constant-speed drive)."""
    model = ef.build_model(params)
    stepper = ef.Stepper(model)
    counts = []
    for k in range(1, n_chunks + 1):
        before = stepper.steps
        stepper.advance(k * dt)
        counts.append(stepper.steps - before)
    stepper.finalize()
    return counts, stepper


def test_adaptive_steps_refine_the_transients_and_coarsen_later():
    params = ef.scenario_params("fig6-passive", overrides=ADAPTIVE)
    counts, stepper = chunked_steps(params, 400)
    assert counts[0] == 10  # the first chunk starts at simulation.step (0.1 ms)
    assert max(counts[5:12]) >= 5  # the ropes become taut around 6 ms: refined again
    late = counts[100:]
    assert sum(late) / len(late) < 1.1  # from 0.1 s on about one step per 1 ms chunk
    assert 0 < stepper.error < 1e-4  # the local error estimate [rad] of the last chunk


def test_step_tolerance_sets_the_accuracy(reference_cache):
    fixed = angles_deg(reference_cache("fig6-passive"))
    devs = []
    for tol in (1e-4, 1e-6):
        r = ef.simulate("fig6-passive", overrides={**ADAPTIVE, "simulation.step_tolerance": tol})
        n = min(len(r.time), len(fixed))
        devs.append(np.abs(angles_deg(r)[:n] - fixed[:n]).max())
    assert devs[1] < devs[0]


def test_jacobian_reuse_saves_jacobians_and_keeps_the_results():
    params = ef.scenario_params("fig6-passive", overrides=ADAPTIVE)
    runs = {}
    for reuse in (True, False):
        model = ef.build_model(params)
        stepper = ef.Stepper(model, reuse_jacobian=reuse)
        angles = []
        for k in range(1, 601):
            stepper.advance(k * 1e-3)
            angles.append(model.joint_state()[0])
        runs[reuse] = (np.degrees(np.array(angles)), stepper.solver.it.newtonJacobiCount)
        stepper.finalize()
    # both converge each step to the Newton tolerance (1e-8): the trajectories agree to far below the
    # integration error (measured 4e-8 deg)
    assert np.abs(runs[True][0] - runs[False][0]).max() < 1e-6
    assert runs[False][1] >= 600  # a new Jacobian at every 1 ms chunk ...
    assert runs[True][1] < 0.6 * runs[False][1]  # ... against 305 with reuse


def test_a_kept_jacobian_may_need_as_many_iterations_as_a_new_one(monkeypatch):
    """Adaptive steps keep the Newton Jacobian across chunks while a chunk needs no more than one iteration per
    step above the last chunk that began with a new one: in the held stimulation of fdp-stimulation on the
    rigid bodies a new Jacobian converges no faster, and renewing it at every chunk (the absolute rule alone)
    costs a Jacobian per 1 ms for the same trajectory. (On the kinematic tree, the default chain here, the
    steps need fewer iterations and both rules keep it: measured 10 Jacobians either way.)"""
    from exufinger.simulation import stepper as stepper_module

    runs = {}
    for rule, stale in (("absolute", -math.inf), ("relative", stepper_module.JACOBIAN_STALE_ITERATIONS)):
        monkeypatch.setattr(stepper_module, "JACOBIAN_STALE_ITERATIONS", stale)
        model = ef.build_model(ef.scenario_params("fdp-stimulation", overrides={"simulation.chain": "bodies"}))
        stepper = ef.Stepper(model)
        angles = []
        for k in range(1, 2501):  # to 2.5 s, into the held stimulation
            stepper.advance(k * 1e-3)
            angles.append(model.joint_state()[0])
        it = stepper.solver.it
        runs[rule] = (np.degrees(angles), it.newtonJacobiCount, it.newtonStepsCount)
        stepper.finalize()
    # measured 3260 against 13 Jacobians, 9731 against 7093 Newton iterations, 3.7e-8 deg apart
    assert runs["absolute"][1] > 2000 and runs["relative"][1] < 100
    assert runs["relative"][2] < 1.1 * runs["absolute"][2]
    assert np.abs(runs["relative"][0] - runs["absolute"][0]).max() < 1e-5


def test_fmu_numerics_cost_per_communication_step_and_accuracy(reference_cache):
    """The FMU's defaults over the Fig. 6 run at 1 ms communication steps: integration steps and Newton
    Jacobians per communication step (deterministic counts, the solver's main costs), and the end posture
    against the reference numerics' fixed 0.1 ms steps."""
    lib = reference_cache("fig6-passive")
    cosim = FingerCoSim(fmu_default_params())
    n = 0
    while not cosim.stop_reached:
        cosim.do_step(cosim.time, 1e-3)
        n += 1
    it = cosim.stepper.solver.it
    # measured 1.14 steps, 0.032 Jacobians and 2.89 Newton iterations per communication step (with the
    # reeving ropes: 1.13, 0.25 and 3.57)
    assert cosim.stepper.steps / n < 1.25
    assert it.newtonJacobiCount / n < 0.1
    assert n == round(lib.t_stop / 1e-3)  # the stop rule fires on the reference run's sample
    end = np.degrees([cosim.outputs[f"theta_{j}"] for j in ef.JOINTS])
    assert np.abs(end - angles_deg(lib)[-1]).max() < 1e-3  # measured 4.3e-4 deg


# ----------------------------------------------------------------------------------------------
# the routing monitor's interval check


def fresh_check(monitor, angles, full):
    """True if ``monitor`` judges the posture valid without its history: by intervals, or by the full path
    evaluation."""
    return monitor.judge(angles, full=full) is None


ROUTINGS = {
    "default": {},
    "PIP sheave on the middle phalanx": {"routing.sheave_segment.PIP": "middle"},
    "MCP and DIP sheaves distal": {"routing.sheave_segment.MCP": "proximal", "routing.sheave_segment.DIP": "distal"},
    "initial posture flexed": {"initial.MCP_deg": 60.0, "initial.PIP_deg": 90.0, "initial.DIP_deg": 45.0},
}
MONITORS = {name: routing.RoutingMonitor(ef.with_overrides(ef.default_params(), ov)) for name, ov in ROUTINGS.items()}

angle = st.floats(min_value=-math.radians(90.0), max_value=math.radians(270.0), allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(name=st.sampled_from(sorted(MONITORS)), angles=st.tuples(angle, angle, angle))
def test_property_interval_check_agrees_with_the_full_check(name, angles):
    monitor = MONITORS[name]
    assert monitor.intervals is not None
    assert fresh_check(monitor, angles, full=False) == fresh_check(monitor, angles, full=True)


def test_interval_ends_are_the_wrap_limits():
    monitor = MONITORS["default"]
    for k, (lo, hi) in monitor.intervals.items():
        for end, outward in ((lo, -1.0), (hi, 1.0)):
            angles = np.zeros(3)
            angles[k] = end
            assert fresh_check(monitor, angles, full=True)  # the end itself is valid
            if abs(end) < math.radians(170.0):  # an end not set by the half-turn scan limit
                angles[k] = end + outward * 1e-6
                assert not fresh_check(monitor, angles, full=True)


def test_routings_whose_wraps_couple_joints_get_the_full_check():
    for key in ("routing.pulleys.proximal", "routing.pulleys.middle"):
        monitor = routing.RoutingMonitor(ef.with_overrides(ef.default_params(), {key: False}))
        assert monitor.intervals is None
        assert monitor.check(np.radians([14.0, 7.0, 7.0])) is None and not monitor.passed_by_intervals


def test_a_skip_after_interval_checks_is_still_caught():
    p = ef.default_params()
    monitor = routing.RoutingMonitor(p)
    lo = monitor.intervals[0][0]
    assert monitor.check(np.array([lo + 0.05, 0.0, 0.0])) is None and monitor.passed_by_intervals
    where, text = monitor.check(np.array([lo - math.radians(8.0), 0.0, 0.0]))
    assert where.endswith("/MCP") and "skipped around" in text


def test_fmu_numerics_follow_force_steps():
    """Steps in the commanded tensions (force drive): adaptive steps are sized from the past, so the step
    across a jump is taken at the current size; the trajectory still follows the reference numerics."""

    def run(params):
        forces = lambda t: {"FDS": 0.8 if t >= 0.1 else 0.2, "FDP": 0.6 if t >= 0.15 else 0.1}  # noqa: E731
        return force_steps(params, 400, forces)[:, :3]

    library, fmu = run(ef.with_numerics(ef.default_params(), "reference")), run(fmu_default_params())
    assert library[-1, 1] - library[99, 1] > 5  # the steps flexed the finger
    deviation = np.abs(fmu - library).max()
    assert deviation < 0.05
    assert_documented("VERIFICATION.md", f"force drive are followed within {deviation:.2g} deg")


def test_fmu_numerics_with_irregular_communication_steps(reference_cache):
    """Communication steps of 0.3 to 3 ms in a random order: the adaptive steps follow each one (a new
    step size means a new Jacobian) and the run stays on the reference numerics' trajectory."""
    lib = reference_cache("fig6-passive")
    cosim = FingerCoSim(fmu_default_params())
    rng = np.random.default_rng(3)
    devs = []
    while cosim.time < 0.5:
        cosim.do_step(cosim.time, float(rng.uniform(3e-4, 3e-3)))
        theta = np.degrees([cosim.outputs[f"theta_{j}"] for j in ef.JOINTS])
        devs.append(max(abs(theta[i] - lib.at(f"theta_{j}_deg", cosim.time)) for i, j in enumerate(ef.JOINTS)))
    assert len(devs) > 250
    # measured 5e-4 deg after the first 20 steps, the same as with the reference numerics (lib.at
    # interpolates the 1 ms samples linearly)
    assert max(devs[20:]) < 0.005
