"""The moment-arm ropes (``simulation.rope_model = "moment_arm"``, exufinger.model.ropes) against Exudyn's reeving
systems: the geometry it rests on, its force law, and the trajectories of every scenario it can run."""

import itertools

import numpy as np
import pytest
import reference
from helpers import PAPER_TENDONS, force_steps, hyperextension_limit_deg, on_reference

import exufinger as ef
from exufinger.cli.app import main
from exufinger.cosim.instance import FmuCore, FmuError
from exufinger.model import kinematics, routing
from exufinger.model.ropes import MomentArmRopes, rope_force, rope_model_problems
from exufinger.params import SEGMENTS, ParameterError
from exufinger.simulation import scenarios

MOMENT_ARM = {"simulation.rope_model": "moment_arm"}
ANGLE_TOLERANCE_DEG = 5e-5  # measured up to 4.3e-6 deg (fig5-no-passive, sens-dip-radius)
TENSION_TOLERANCE_N = 1e-4  # measured up to 3.0e-5 N
LENGTH_TOLERANCE_M = 1e-9


def _usable(name: str) -> bool:
    return not rope_model_problems(ef.scenario_params(name, overrides=MOMENT_ARM))


USABLE = [n for n in scenarios.names("reproduction") if _usable(n)]
REFUSED = [n for n in scenarios.names("reproduction") if not _usable(n)]


def test_the_pulley_experiments_are_the_refused_ones():
    assert set(REFUSED) == {"fig7-no-proximal-pulleys", "no-pulleys", "no-pulleys-1x"}


def _arm_ropes(params) -> MomentArmRopes:
    theta0 = np.radians(params.initial.angles_deg())
    lengths = {t: routing.reeving(params, t, theta0).length for t in PAPER_TENDONS}
    phi = kinematics.segment_poses(params, theta0)
    return MomentArmRopes(params, [phi[s][1] for s in SEGMENTS[1:]], theta0, lengths, PAPER_TENDONS)


def _assert_linear_length(params, n: int, tolerance: float) -> None:
    ropes = _arm_ropes(params)
    intervals = routing.RoutingMonitor(params).intervals
    assert intervals is not None
    rng = np.random.default_rng(3)
    for _ in range(n):
        theta = [rng.uniform(max(lo, -1.0), min(hi, 2.5)) for lo, hi in (intervals[k] for k in range(3))]
        for t in PAPER_TENDONS:
            assert ropes.length(t, theta) == pytest.approx(routing.reeving(params, t, theta).length, abs=tolerance)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"routing.sheave_segment.PIP": "middle", "routing.sheave_segment.MCP": "proximal"},
        {"tendon.FDP.moment_arm.DIP": 0.008, "routing.clearance": 0.004},
        {"routing.pulleys.distal": False},
        {"routing.pulleys.metacarpal": False, "routing.sheave_segment.MCP": "proximal"},
    ],
)
def test_path_length_is_linear_in_the_joint_angles(overrides):
    """The claim the element rests on: inside the routing's range the reeving geometry's length is
    L(theta0) - sum r_j (theta_j - theta0_j), at random postures of the whole range (also for the
    pulley removals that keep a sheave at every crossed joint)."""
    params = ef.with_overrides(ef.default_params(), overrides)
    assert not rope_model_problems(ef.with_overrides(params, MOMENT_ARM))
    _assert_linear_length(params, 50, 1e-12)


def test_every_accepted_routing_has_a_linear_length():
    """All 16 pulley and 8 sheave-owner combinations: each one moment_arm accepts is linear."""
    accepted = 0
    owners = [
        (a, b, c) for a in ("metacarpal", "proximal") for b in ("proximal", "middle") for c in ("middle", "distal")
    ]
    for present in itertools.product((True, False), repeat=4):
        for owner in owners:
            overrides = {
                **{f"routing.pulleys.{s}": p for s, p in zip(SEGMENTS, present)},
                **{f"routing.sheave_segment.{j}": o for j, o in zip(ef.JOINTS, owner)},
            }
            params = ef.with_overrides(ef.default_params(), {**overrides, **MOMENT_ARM})
            if rope_model_problems(params):
                continue
            accepted += 1
            _assert_linear_length(params, 5, 1e-10)
    assert 8 < accepted < 128  # every routing with all pulleys, some with pulleys removed, not all


def test_generalized_forces_are_the_tension_on_the_length_gradient():
    """Q = -F dL/dq on the rotations and -F on the drive coordinates (finite differences of the length)."""
    params = ef.default_params()
    ropes = _arm_ropes(params)
    rng = np.random.default_rng(5)
    q = np.concatenate([rng.uniform(-0.3, 0.3, 3), [0.002, 0.003]])
    q_t = rng.uniform(-1.0, 1.0, 5) * [1, 1, 1, 0.01, 0.01]
    forces = ropes.generalized_forces(list(q), list(q_t))
    ref = ropes.reference_phi

    def lengths(qq):
        phi = [ref[i] + qq[i] for i in range(3)]
        theta = [-phi[0], phi[0] - phi[1], phi[1] - phi[2]]
        omega = [-q_t[0], q_t[0] - q_t[1], q_t[1] - q_t[2]]
        return {
            t: (ropes.length(t, theta), ropes.tension(t, theta, omega, qq[3 + k], q_t[3 + k]))
            for k, t in enumerate(PAPER_TENDONS)
        }

    at = lengths(q)
    assert all(f > 0.1 for _, f in at.values())  # both ropes taut: the test sees the stiff branch
    h = 1e-7
    for i in range(3):
        dq = np.zeros(5)
        dq[i] = h
        plus, minus = lengths(q + dq), lengths(q - dq)
        expected = sum(-at[t][1] * (plus[t][0] - minus[t][0]) / (2 * h) for t in PAPER_TENDONS)
        assert forces[i] == pytest.approx(expected, rel=1e-6)
    for k, t in enumerate(PAPER_TENDONS):
        assert forces[3 + k] == -at[t][1]


@pytest.mark.parametrize(
    "L, L_t, L0, L0_t",
    [
        (0.1501, 0.0, 0.15, 0.0),
        (0.15, 0.01, 0.15, -0.02),
        (0.1499, 0.0, 0.15, 0.0),
        (0.15, -0.05, 0.15, 0.0),
        (0.1500001, -1e-5, 0.15, 0.0),
        (0.12, 0.0, 0.15, 0.03),
    ],
)
def test_rope_force_law_is_the_reference_one(L, L_t, L0, L0_t):
    """ropes.rope_force against the independent reference's law (tests/reference), taut and slack."""
    params = ef.default_params()
    expected = reference.Rope({"params": ef.to_dict(params)}).force(L, L_t, L0, L0_t)
    assert rope_force(params.rope, L, L_t, L0, L0_t) == pytest.approx(expected, rel=1e-13, abs=1e-18)


@pytest.mark.parametrize("name", USABLE)
def test_moment_arm_ropes_follow_the_reeving_systems(name, reference_cache):
    """Every scenario with all pulleys, at the reference numerics: the same stop sample, angles, tensions and
    path lengths."""
    reeving, arm = reference_cache(name), ef.simulate(name, overrides=on_reference(MOMENT_ARM))
    assert reeving.params.simulation.rope_model == "reeving"
    assert arm.stop_reason == reeving.stop_reason and len(arm.time) == len(reeving.time)
    for j in ef.JOINTS:
        assert np.abs(arm[f"theta_{j}_deg"] - reeving[f"theta_{j}_deg"]).max() < ANGLE_TOLERANCE_DEG
    for t in PAPER_TENDONS:
        assert np.abs(arm[f"tension_{t}"] - reeving[f"tension_{t}"]).max() < TENSION_TOLERANCE_N
        assert np.abs(arm[f"path_length_{t}"] - reeving[f"path_length_{t}"]).max() < LENGTH_TOLERANCE_M
        assert (arm[f"slack_{t}"] != reeving[f"slack_{t}"]).sum() <= 1  # at most the take-up sample differs


@pytest.mark.parametrize("name", REFUSED)
def test_routings_without_a_sheave_at_every_joint_are_refused(name):
    with pytest.raises(ParameterError) as info:
        ef.simulate(name, overrides=MOMENT_ARM)
    text = str(info.value)
    assert "simulation.rope_model = 'moment_arm'" in text
    assert "simulation.rope_model = 'reeving'" in text and "pulleys removed on:" in text


def test_cli_refusal_is_one_line_exit_2(capsys):
    code = main(["run", "no-pulleys", "--set", "simulation.rope_model=moment_arm"])
    err = capsys.readouterr().err
    assert code == 2 and "simulation.rope_model = 'moment_arm'" in err and "Traceback" not in err


def test_fmu_build_refuses_a_pulley_removal_with_the_moment_arm_ropes(tmp_path, capsys):
    """The FMU's numerics include the moment-arm ropes: a build that removes the PIP sheave says what to set."""
    out = tmp_path / "f.fmu"
    assert main(["fmu", "build", "--out", str(out), "--set", "routing.pulleys.proximal=false"]) == 2
    assert "simulation.rope_model = 'reeving'" in capsys.readouterr().err and not out.exists()
    assert (
        main(
            [
                "fmu",
                "build",
                "--out",
                str(out),
                "--set",
                "routing.pulleys.proximal=false",
                "--set",
                "simulation.rope_model=reeving",
            ]
        )
        == 0
        and out.exists()
    )


def test_python_and_symbolic_moment_arm_ropes_agree():
    python = ef.simulate("fig6-passive", overrides=on_reference(MOMENT_ARM))
    symbolic = ef.simulate(
        "fig6-passive", overrides=on_reference({**MOMENT_ARM, "simulation.user_functions": "symbolic"})
    )
    assert len(python.time) == len(symbolic.time)
    for sig in ("theta_MCP_deg", "theta_PIP_deg", "theta_DIP_deg"):
        assert np.abs(python[sig] - symbolic[sig]).max() < 1e-7
    for t in PAPER_TENDONS:
        assert np.abs(python[f"tension_{t}"] - symbolic[f"tension_{t}"]).max() < 1e-6


def test_force_drive_follows_the_reeving_systems():
    """Commanded tensions (the drive coordinate free, pulled by a load): both rope elements agree (at the
    reference numerics' fixed steps)."""

    def run(rope_model):
        reference = ef.with_numerics(ef.default_params(), "reference")
        params = ef.with_overrides(reference, {"simulation.rope_model": rope_model})
        return force_steps(params, 300, lambda t: {"FDS": 0.8 if t >= 0.1 else 0.2, "FDP": 0.6})

    reeving, arm = run("reeving"), run("moment_arm")
    assert reeving[-1, 1] - reeving[0, 1] > 5  # the tensions flexed the finger
    assert np.abs(arm[:, :3] - reeving[:, :3]).max() < ANGLE_TOLERANCE_DEG
    assert np.abs(arm[:, 3:] - reeving[:, 3:]).max() < TENSION_TOLERANCE_N


def test_leaving_the_routing_range_is_the_same_fault():
    """Past the wrap range the linear length no longer holds; the routing monitor stops both rope
    elements at the same sample with the same message (cf. tests/adversarial/test_robustness.py)."""
    start = hyperextension_limit_deg(ef.scenario_params("fig5-no-passive"), "MCP") + 2.0
    errors = []
    for overrides in ({"simulation.rope_model": "reeving"}, MOMENT_ARM):
        with pytest.raises(ef.SimulationError) as info:
            ef.simulate("fig5-no-passive", overrides={**overrides, "initial.MCP_deg": start})
        errors.append(info.value)
    assert errors[0].where == errors[1].where and errors[0].where.endswith("/MCP")
    assert errors[0].time == errors[1].time and str(errors[0]) == str(errors[1])


def test_fmu_with_a_pulley_removed_needs_the_reeving_ropes():
    """The FMU defaults use the moment-arm ropes: removing a pulley alone is an error state that says what
    to set; with the reeving ropes (or 'auto') set as well the FMU runs."""
    core = FmuCore()
    core.set("routing.pulleys.proximal", False)
    with pytest.raises(FmuError) as info:
        core.exit_initialization_mode()
    assert "simulation.rope_model = 'reeving'" in str(info.value) and core.error is not None
    for rope_model in ("reeving", "auto"):
        core = FmuCore()
        core.set("routing.pulleys.proximal", False)
        core.set("simulation.rope_model", rope_model)
        core.exit_initialization_mode()
        core.do_step(0.0, 1e-3)
        assert core.time == pytest.approx(1e-3) and core.get("theta_MCP") > 0, rope_model
