"""Eq. (1) of the paper: the pure function against hand-evaluated numbers, and the Exudyn connectors
against the pure function along a simulated run."""

import math

import numpy as np
import pytest

import exufinger as ef
from exufinger.model.passive import joint_torque
from exufinger.params import with_overrides


def test_static_torque_by_hand_own_reading():
    p = with_overrides(ef.default_params(), {"passive.static_argument": "own"}).passive
    th = np.array([0.3, 0.6, 0.5])
    # DIP at 0.5 rad, omega 0, no history change: -0.103*0.125 + 0.102*0.25 - 0.052*0.5 - 0.019
    assert joint_torque(p, "DIP", th, 0.0, 0.5) == pytest.approx(-0.032375, abs=1e-12)
    # MCP: -0.071*0.027 + 0.145*0.09 - 0.154*0.3 + 0.029
    assert joint_torque(p, "MCP", th, 0.0, 0.3) == pytest.approx(-0.071 * 0.027 + 0.145 * 0.09 - 0.0462 + 0.029)


def test_relative_reading_uses_proximal_joint():
    p = ef.default_params().passive  # static_argument = relative
    th = np.array([0.3, 0.6, 0.5])
    arg = 0.6 - 0.3  # PIP minus MCP
    expected = 0.056 * arg**3 + 0.016 * arg**2 - 0.132 * arg + 0.015
    assert joint_torque(p, "PIP", th, 0.0, 0.6) == pytest.approx(expected, abs=1e-12)


def test_damping_and_history_terms_and_their_signs():
    base = with_overrides(ef.default_params(), {"passive.static_argument": "own"})
    th = np.array([0.2, 0.4, 0.3])
    tau0 = joint_torque(base.passive, "PIP", th, 0.0, 0.4)
    # damping: -B * omega
    assert joint_torque(base.passive, "PIP", th, 2.0, 0.4) - tau0 == pytest.approx(-0.0105 * 2.0)
    k = 1.06 * 0.16 - 0.76 * 0.4 + 0.40
    # paper reading: Delta = theta(t-d) - theta(t) = 0.35 - 0.4 = -0.05, term -K*Delta = +0.05 K
    assert joint_torque(base.passive, "PIP", th, 0.0, 0.35) - tau0 == pytest.approx(0.05 * k)
    damping = with_overrides(base, {"passive.history_sign": "damping"})
    assert joint_torque(damping.passive, "PIP", th, 0.0, 0.35) - tau0 == pytest.approx(-0.05 * k)
    scaled = with_overrides(base, {"passive.PIP.scale": 1.5})
    assert joint_torque(scaled.passive, "PIP", th, 2.0, 0.35) == pytest.approx(
        1.5 * joint_torque(base.passive, "PIP", th, 2.0, 0.35)
    )


@pytest.mark.parametrize("reading", ["relative", "own"])
def test_connector_torque_equals_eq1_along_a_run(reading):
    """The torque the Exudyn connector of the Python user functions (the reference numerics) applies equals
    eq. (1) at the recorded state (1e-9 N m)."""
    import exudyn as exu

    reference = ef.with_numerics(ef.default_params(), "reference")
    params = ef.scenario_params(
        "fig6-passive", reference, {"passive.static_argument": reading, "simulation.t_end": 0.2}
    )
    model = ef.build_model(params)
    stepper = ef.Stepper(model)
    for k in range(1, 21):
        stepper.advance(0.01 * k)
        expected = model.passive_torques(stepper.t)
        applied = [model.mbs.GetObjectOutput(model.springs[j], exu.OutputVariableType.TorqueLocal) for j in ef.JOINTS]
        assert np.allclose(applied, expected, atol=1e-9, rtol=0), (stepper.t, applied, expected)
    stepper.finalize()
    assert math.degrees(model.joint_state()[0][1]) > 10  # the PIP did flex: the check saw real motion
