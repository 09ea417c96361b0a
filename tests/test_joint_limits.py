"""Anatomical joint ranges (``joint_limits``): the paper's runs are unchanged to the bit, a drive that never
stops keeps every joint near its range, the stop works in both directions, and faults name the direction."""

import math

import numpy as np
import pytest
from helpers import PAPER_TENDONS, assert_documented

import exufinger as ef
from exufinger.cosim.variables import FMU_NUMERICS
from exufinger.params import ParameterError, from_dict, to_toml
from exufinger.simulation import scenarios

FOREVER = {"simulation.stop_angle_deg": 180.0, "simulation.t_end": 2.0}
"""A length drive that goes on for 2 s: a master that ignores the stop request (3.4 and 4.1 cm/s)."""


def ends(params, joint):
    rng = params.joint_limits.joint(joint)
    return rng.extension_deg, rng.flexion_deg


@pytest.mark.parametrize("name", scenarios.names("reproduction"))
def test_the_limits_leave_every_paper_run_unchanged(run_cache, name):
    with_limits = run_cache(name)
    assert with_limits.params.joint_limits.enabled
    without = ef.simulate(name, overrides={"joint_limits.enabled": False})
    assert with_limits.t_stop == without.t_stop
    for signal in [f"theta_{j}_deg" for j in ef.JOINTS] + [f"tension_{t}" for t in PAPER_TENDONS]:
        np.testing.assert_array_equal(with_limits[signal], without[signal], err_msg=signal)


def test_the_page_counts_the_paper_runs_the_test_above_compares():
    n = len(scenarios.names("reproduction"))
    assert_documented("MODEL.md", f"with and without the limits all {n} scenarios give bit-identical results (tested)")


@pytest.mark.parametrize("numerics", ["fmu", pytest.param("library", marks=pytest.mark.slow)])
def test_a_drive_that_never_stops_keeps_the_joints_at_their_ends(numerics):
    """The length drive pulls on with the joints at their ends: the limits hold them there until the rope
    tension passes what a tendon can carry, and the run ends there with an error naming the tendon."""
    overrides = {**FOREVER, **(FMU_NUMERICS if numerics == "fmu" else {})}
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate("fig6-passive", overrides=overrides)
    assert "more than a tendon can carry" in str(info.value) and info.value.where in PAPER_TENDONS, str(info.value)
    r = info.value.partial
    p = r.params
    for j in ef.JOINTS:
        lo, hi = ends(p, j)
        theta = r[f"theta_{j}_deg"]
        # at 1 kN of rope tension (about 13 N m on the MCP) the 1e4 N m/rad stops give way by < 0.1 deg
        assert lo - 1.0 < theta.min() and theta.max() < hi + 1.0, (j, theta.min(), theta.max())
    assert r["theta_PIP_deg"].max() > ends(p, "PIP")[1]  # it really was pushed into the stop
    assert_documented("MODEL.md", "up to then every joint stays within 1 deg of its end (tests/test_joint_limits.py)")
    assert r.t_stop > 0.5 and np.isfinite(r["tension_FDS"]).all()


def test_without_limits_the_same_drive_fails_at_the_pip_without_blaming_hyperextension():
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate(
            "fig6-passive",
            overrides={**FOREVER, **FMU_NUMERICS, "joint_limits.enabled": False, "simulation.stop_joint": "MCP"},
        )  # the PIP passes 180 deg
    text = str(info.value)
    # it whips round: refused as faster than any finger joint (before the routing fault that used to say
    # "hyperextension")
    assert info.value.where == "PIP" and "deg/s" in text and "hyperextension" not in text, text


@pytest.mark.parametrize("joint, angle, side", [("PIP", 250.0, "flexion"), ("MCP", -40.0, "hyperextension")])
def test_routing_faults_name_the_direction(joint, angle, side):
    from exufinger.model.routing import RoutingMonitor

    p = ef.with_overrides(ef.default_params(), {"joint_limits.enabled": False})
    theta = [math.radians(a) for a in p.initial.angles_deg()]
    theta[ef.JOINTS.index(joint)] = math.radians(angle)
    where, text = RoutingMonitor(p).check(theta)
    assert where.endswith(f"/{joint}") and f"{joint} {side} beyond" in text, text


def test_a_constant_tension_rests_on_the_flexion_end_in_torque_balance():
    p = ef.with_overrides(ef.default_params(), FMU_NUMERICS)
    model = ef.build_model(p, drive="force")
    force = 20.0
    model.drive.force.update({"FDS": force, "FDP": force})
    stepper = ef.Stepper(model)
    for k in range(1, 501):
        stepper.advance(k * 1e-3)
    stepper.finalize()
    theta, omega = model.joint_state()
    hi = math.radians(ends(p, "PIP")[1])
    # the PIP is pressed past its end until the limit torque balances the tendon and passive torques
    arms = p.tendon["FDS"].moment_arm["PIP"] + p.tendon["FDP"].moment_arm["PIP"]
    passive = model.passive_torques(stepper.t)[1]
    overshoot = theta[1] - hi
    assert 0 < overshoot < math.radians(1.0)
    assert p.joint_limits.stiffness * overshoot == pytest.approx(force * arms + passive, rel=0.02)
    assert abs(omega[1]) < 1e-3


def test_the_extension_end_stops_an_extending_joint():
    # without passive torque the MCP extends from 14 to 7.6 deg (Fig. 5): an extension end at 10 deg stops it
    r = ef.simulate("fig5-no-passive", overrides={"joint_limits.MCP.extension_deg": 10.0})
    free = ef.simulate("fig5-no-passive")
    assert free["theta_MCP_deg"].min() < 8.0
    assert 9.5 < r["theta_MCP_deg"].min() < 10.1  # held at the end (measured 10.013: the stop damps the approach)


def test_range_values_are_checked():
    base = ef.default_params()
    with pytest.raises(
        ParameterError, match=r"initial.PIP_deg = 110.0: outside the joint's range \(joint_limits.PIP: -10 to 100 deg\)"
    ):
        ef.with_overrides(base, {"initial.PIP_deg": 110.0})
    with pytest.raises(ParameterError, match=r"joint_limits.DIP.extension_deg = -10.0: must be below"):
        ef.with_overrides(
            base,
            {
                "joint_limits.DIP.flexion_deg": -20.0,
                "joint_limits.DIP.extension_deg": -10.0,
                "initial.DIP_deg": -15.0,
                "joint_limits.enabled": False,
            },
        )
    with pytest.raises(ParameterError, match=r"joint_limits.stiffness"):
        ef.with_overrides(base, {"joint_limits.stiffness": -1.0})
    # limits off: any initial posture the routing allows
    assert ef.with_overrides(base, {"initial.PIP_deg": 110.0, "joint_limits.enabled": False}).initial.PIP_deg == 110.0


def test_a_parameter_file_from_before_the_limits_loads_without_them():
    import tomllib

    data = tomllib.loads(to_toml(ef.default_params()))
    del data["joint_limits"]
    old = from_dict(data)
    assert old.joint_limits.enabled is False
    assert ef.build_model(old).joint_limits == {}
