"""The co-simulation class under the FMU: inputs, stepping, outputs, force drive, state save/restore."""

import json
import math

import numpy as np
import pytest
from helpers import PAPER_TENDONS, assert_documented, on_reference, sci

import exufinger as ef
from exufinger.cosim.engine import FingerCoSim
from exufinger.cosim.instance import FmuCore
from exufinger.cosim.variables import INPUTS, OUTPUTS, PARAMETERS, UNITS, fmu_default_params, fmu_variables
from exufinger.model.passive import static_torque
from exufinger.params import with_overrides

DT = 1e-3


def no_ramp_params(**overrides):
    """fig6-passive with the internal shortening ramp off (the input carries the whole shortening), on the
    reference numerics of the library run it is compared with."""
    return ef.scenario_params(
        "fig6-passive", overrides=on_reference({"tendon.FDS.speed": 0.0, "tendon.FDP.speed": 0.0, **overrides})
    )


def joint_angles(cosim):
    return np.array([cosim.outputs[f"theta_{j}"] for j in ef.JOINTS])


def run_input_ramp(cosim, speeds, n):
    """n communication steps with the shortening input u_k = speed * t_k sampled at each step's start."""
    angles = []
    for _ in range(n):
        for t in PAPER_TENDONS:
            cosim.set_input(f"shortening_{t}", speeds[t] * cosim.time)
        cosim.do_step(cosim.time, DT)
        angles.append(joint_angles(cosim))
    return np.array(angles)


@pytest.fixture(scope="module")
def library_run():
    """The library's Fig. 6 run to 0.25 s on the reference numerics (fixed 0.1 ms steps)."""
    return ef.simulate("fig6-passive", numerics="reference", simulation__t_end=0.25)


def test_input_ramp_and_internal_ramp_reproduce_the_library_run(library_run):
    ref = np.column_stack([library_run[f"theta_{j}"][1:] for j in ef.JOINTS])
    n = len(ref)
    speeds = {t: library_run.params.tendon.get(t).speed for t in PAPER_TENDONS}
    by_input = run_input_ramp(FingerCoSim(no_ramp_params()), speeds, n)
    half = {f"tendon.{t}.speed": 0.5 * speeds[t] for t in PAPER_TENDONS}
    by_both = run_input_ramp(FingerCoSim(no_ramp_params(**half)), {t: 0.5 * speeds[t] for t in PAPER_TENDONS}, n)
    internal = FingerCoSim(library_run.params)
    by_ramp = []
    for _ in range(n):
        internal.do_step(internal.time, DT)
        by_ramp.append(joint_angles(internal))
    assert math.degrees(ref[-1, 1] - ref[0, 1]) > 10  # the PIP flexed: the comparison saw real motion
    # the internal ramp is the library run
    assert np.abs(np.degrees(np.array(by_ramp) - ref)).max() < 1e-6
    # a sampled input cannot tell the drive its slope during the first two steps (the library's drive
    # coordinate starts at the shortening speed); the rope is still slack then, but its damping term
    # DA*dL0/dt sees the different drive velocity: within 0.2 deg (the FMU's accuracy target, docs/FMU.md),
    # and 1e-3 deg at the end
    for got in (by_input, by_both):
        assert np.abs(np.degrees(got - ref)).max() < 0.2
        assert np.abs(np.degrees(got[-1] - ref[-1])).max() < 1e-3
    dev = np.abs(np.degrees(by_input - ref)).max(axis=1)  # per communication step, steps end at (k + 1) ms
    worst = int(dev.argmax())
    assert_documented(
        "FMU.md",
        f"deviates from the library run by up to {dev[worst]:.3f} deg at {worst + 1} ms, at most "
        f"{dev[19:].max():.3f} deg from 20 ms on and {sci(dev[-1])} deg at 0.25 s",
        f"half as input: {np.abs(np.degrees(by_both - ref)).max():.3f} deg",
    )


def test_length_reconstruction_is_continuous_and_exact_for_a_ramp():
    cosim = FingerCoSim(no_ramp_params())
    v = 0.03
    drive = cosim.model.drive
    previous_end = 0.0
    for k in range(6):
        t = cosim.time
        cosim.set_input("shortening_FDS", v * t)
        cosim.do_step(t, DT)
        assert drive.shortening("FDS", t) == pytest.approx(previous_end, abs=1e-15)  # no jump at t_k
        previous_end = drive.shortening("FDS", t + DT)
        for x in (0.0, 0.3, 1.0):
            s = drive.shortening("FDS", t + x * DT)
            if k >= 2:
                assert s == pytest.approx(v * (t + x * DT), abs=1e-15)
            else:
                assert 0.0 <= v * (t + x * DT) - s <= v * DT + 1e-15


def test_communication_step_not_a_multiple_of_the_internal_step(library_run):
    cosim = FingerCoSim(library_run.params)
    h = library_run.params.simulation.step
    dt = 2.5 * h
    for k in range(1, 41):
        cosim.do_step(cosim.time, dt)
        assert cosim.time == pytest.approx(k * dt, abs=1e-12)
    ref = np.array([library_run.at(f"theta_{j}", cosim.time) for j in ef.JOINTS])
    # three steps of h/1.2 instead of h: the same trajectory up to the integration error
    assert np.abs(np.degrees(joint_angles(cosim) - ref)).max() < 0.05


def test_state_round_trip_through_json_is_exact():
    cosim = FingerCoSim(ef.scenario_params("fig6-passive"))
    for _ in range(120):
        cosim.do_step(cosim.time, DT)
    state = json.loads(json.dumps(cosim.get_state()))
    first = []
    for _ in range(60):
        cosim.do_step(cosim.time, DT)
        first.append(dict(cosim.outputs))
    cosim.set_state(state)
    assert cosim.time == state["time"]
    again = []
    for _ in range(60):
        cosim.do_step(cosim.time, DT)
        again.append(dict(cosim.outputs))
    assert again == first  # bit for bit
    assert math.degrees(first[-1]["theta_PIP"] - first[0]["theta_PIP"]) > 1  # and the finger moved meanwhile
    fresh = FingerCoSim(ef.scenario_params("fig6-passive"))
    fresh.set_state(state)
    fresh.do_step(fresh.time, DT)
    assert fresh.outputs == first[0]


def test_reset_starts_over():
    cosim = FingerCoSim(ef.scenario_params("fig6-passive"))
    start = dict(cosim.outputs)
    for _ in range(30):
        cosim.do_step(cosim.time, DT)
    first = dict(cosim.outputs)
    cosim.reset()
    assert cosim.time == 0.0 and cosim.outputs == start
    for _ in range(30):
        cosim.do_step(cosim.time, DT)
    assert cosim.outputs == first


def test_two_instances_do_not_interfere():
    params = no_ramp_params()
    solo = {}
    for name, s in (("a", 0.02), ("b", 0.05)):
        c = FingerCoSim(params)
        solo[name] = run_input_ramp(c, {"FDS": s, "FDP": 1.2 * s}, 40)
    a, b = FingerCoSim(params), FingerCoSim(params)
    both = {"a": [], "b": []}
    for _ in range(40):
        for name, c, s in (("a", a, 0.02), ("b", b, 0.05)):
            c.set_input("shortening_FDS", s * c.time)
            c.set_input("shortening_FDP", 1.2 * s * c.time)
            c.do_step(c.time, DT)
            both[name].append(joint_angles(c))
    for name in solo:
        np.testing.assert_array_equal(np.array(both[name]), solo[name])


def test_force_drive_settles_where_tendon_torques_balance_the_static_passive_torque():
    params = ef.scenario_params("fig6-passive")
    cosim = FingerCoSim(params, drive="force")
    forces = {"FDS": 0.8, "FDP": 0.6}
    for t, f in forces.items():
        cosim.set_input(f"force_{t}", f)
    for _ in range(1500):
        cosim.do_step(cosim.time, DT)
    out = cosim.outputs
    for t, f in forces.items():
        assert out[f"tension_{t}"] == pytest.approx(f, abs=1e-4)
    assert max(abs(out[f"omega_{j}"]) for j in ef.JOINTS) < 1e-2
    theta = joint_angles(cosim)
    assert math.degrees(theta[1]) - params.initial.PIP_deg > 10
    # constant moment arms (all sheaves present): each joint sees sum(T * r) from the tendons crossing it
    shares = {}
    for i, j in enumerate(ef.JOINTS):
        tendon_torque = sum(f * params.tendon.get(t).moment_arm.get(j, 0.0) for t, f in forces.items())
        arg = theta[i] - (theta[i - 1] if i > 0 else 0.0)  # the default 'relative' reading
        residual = tendon_torque + static_torque(params.passive, j, arg)
        assert abs(residual) < 0.01 * tendon_torque, (j, residual, tendon_torque)
        assert out[f"torque_passive_{j}"] == pytest.approx(-tendon_torque, rel=0.01)
        shares[j] = 100 * abs(residual) / tendon_torque
    largest = max(shares, key=shares.get)
    assert_documented(
        "FMU.md",
        f"(residual below {math.ceil(shares[largest] * 10) / 10:.1f} %, "
        f"largest {shares[largest]:.2f} % at the {largest},",
    )


def test_force_drive_ignores_negative_commands():
    cosim = FingerCoSim(ef.scenario_params("fig6-passive"), drive="force")
    cosim.set_input("force_FDS", -5.0)
    cosim.set_input("force_FDP", -5.0)
    for _ in range(50):
        cosim.do_step(cosim.time, DT)
    assert cosim.model.drive.force == {"FDS": 0.0, "FDP": 0.0}
    assert cosim.outputs["slack_FDS"] and cosim.outputs["slack_FDP"]


def test_symbolic_user_functions_give_the_same_run():
    runs = []
    for kind in ("python", "symbolic"):
        cosim = FingerCoSim(
            ef.scenario_params("fig6-passive", overrides=on_reference({"simulation.user_functions": kind})),
            drive="force",
        )
        cosim.set_input("force_FDS", 1.0)
        cosim.set_input("force_FDP", 0.5)
        for _ in range(100):
            cosim.do_step(cosim.time, DT)
        runs.append(joint_angles(cosim))
    assert math.degrees(runs[0][1]) - ef.default_params().initial.PIP_deg > 5
    assert np.abs(runs[0] - runs[1]).max() < 1e-8


def test_bad_calls_are_refused():
    with pytest.raises(ValueError, match="not one of length, force"):
        FingerCoSim(ef.default_params(), drive="speed")
    cosim = FingerCoSim(ef.default_params())
    with pytest.raises(ValueError, match="but the finger is at t = 0.0"):
        cosim.do_step(0.5, DT)
    with pytest.raises(KeyError, match="unknown input 'shortening'"):
        cosim.set_input("shortening", 0.0)
    with pytest.raises(ValueError, match="not finite"):
        cosim.set_input("force_FDS", math.nan)


def test_variable_table_is_complete():
    variables = fmu_variables()
    names = [v.name for v in variables]
    assert len(names) == len(set(names))
    assert set(INPUTS) | set(OUTPUTS) | set(PARAMETERS) <= set(names)
    for v in variables:
        assert v.description
        assert (v.unit in UNITS) if v.type == "Real" else v.unit == ""
    # every parameter is a key the model accepts, with its current value
    core = FmuCore()
    assert core.base == fmu_default_params()
    present = {k: v for k, v in core.values.items() if k in PARAMETERS and not core.absent_key(k)}
    assert core.absent == ("EDC",)  # the paper preset has no extensor: its FMU variables are inert
    assert with_overrides(ef.default_params(), present) == core.base


def test_fmu_core_maps_parameters_and_freezes_fixed_ones():
    core = FmuCore()
    with pytest.raises(ValueError, match="initial.PIP_deg = 500.0: out of range"):
        core.set("initial.PIP_deg", 500.0)
    with pytest.raises(ValueError, match="drive = 'speed'"):
        core.set("drive", "speed")
    core.set("initial.PIP_deg", 20.0)
    assert core.get("theta_PIP") == pytest.approx(math.radians(20.0))  # builds the model on demand
    core.set("initial.PIP_deg", 25.0)  # still in initialization: the model is rebuilt
    core.exit_initialization_mode()
    assert core.cosim.params.initial.PIP_deg == 25.0
    with pytest.raises(ValueError, match="fixed parameter"):
        core.set("initial.PIP_deg", 30.0)
    with pytest.raises(ValueError, match=r"tendon\.FDS\.speed = -1\.0: out of range"):
        core.set("tendon.FDS.speed", -1.0)
    core.set("tendon.FDS.speed", 0.01)  # tunable
    assert core.cosim.speed["FDS"] == 0.01
    core.set("shortening_FDP", 1e-3)
    assert core.cosim.inputs["shortening_FDP"] == 1e-3
    state = json.loads(json.dumps(core.get_state()))
    core.do_step(0.0, DT)
    after = core.get("theta_PIP")
    core.set_state(state)
    core.do_step(0.0, DT)
    assert core.get("theta_PIP") == after


def test_get_many_gives_what_get_gives_for_every_mix_of_variables():
    # get_many reads a set of outputs through one cached itemgetter; any other set name by name
    core = FmuCore()
    outputs = [n for n in OUTPUTS if n in core.variables]
    mixes = {
        "outputs": tuple(outputs),
        "outputs as a list": list(outputs),
        "one output": ("theta_PIP",),
        "repeated outputs": ("theta_MCP", "theta_MCP", "tension_FDS"),
        "outputs and a parameter": ("theta_PIP", "initial.PIP_deg", "tension_FDP"),
        "outputs and an input": ("shortening_FDS", "theta_DIP"),
        "none": (),
    }
    core.set("shortening_FDS", 2e-4)
    core.exit_initialization_mode()
    for k in range(3):
        for why, names in mixes.items():
            got = core.get_many(names)
            assert got == [core.get(n) for n in names], (why, k)
            assert [type(v) for v in got] == [type(core.get(n)) for n in names], (why, k)
        core.do_step(k * DT, DT)
    with pytest.raises(KeyError):
        core.get_many(("theta_PIP", "no_such_variable"))
    # in the error state without a model the outputs read as nan, through the cached getter too
    broken = FmuCore()
    broken.error = "a reason"
    assert all(math.isnan(v) for v in broken.get_many(("theta_MCP", "tension_FDS")))
    assert broken.get_many(("initial.PIP_deg", "theta_PIP"))[0] == broken.values["initial.PIP_deg"]
