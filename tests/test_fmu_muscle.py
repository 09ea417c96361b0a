"""The finger FMU driven by its muscles (drive = "excitation" or "stimulation", docs/MUSCLE.md): the same run
as the library's, the inputs' ranges, the muscle outputs, and a saved state that continues bit for bit."""

import numpy as np
import pytest
from fmi_slave import OK, VERSIONS, WARNING, Slave
from helpers import PAPER_TENDONS

import exufinger as ef
from exufinger.cosim.variables import fmu_default_params
from exufinger.model.muscle import recruitment
from exufinger.simulation.runner import run_params

THETAS = ["theta_MCP", "theta_PIP", "theta_DIP"]
MUSCLE_OUTPUTS = [
    f"{k}_{t}" for k in ("activation", "fiber_length", "fiber_velocity", "muscle_force") for t in PAPER_TENDONS
]


def _run(slave, inputs, n):
    slave.set(inputs)
    rows = []
    for _ in range(n):
        assert slave.step(slave.t, 1e-3) == OK
        slave.t += 1e-3
        rows.append(slave.get(THETAS + MUSCLE_OUTPUTS + ["tension_FDS", "tension_FDP"]))
    return np.array(rows)


@pytest.mark.parametrize("fmi", VERSIONS)
def test_excitation_drive_runs_as_the_library_does(fmus, fmi):
    s = Slave(fmus[fmi], start={"drive": "excitation", "stop_at_angle": False})
    rows = _run(s, {"excitation_FDS": 0.03, "excitation_FDP": 0.03}, 300)
    s.close()
    params = ef.with_overrides(
        fmu_default_params(),
        {"drive.mode": "excitation", "drive.FDS": [[0.0, 0.03]], "drive.FDP": [[0.0, 0.03]], "simulation.t_end": 0.3},
    )
    lib = run_params(params)
    fmu_deg = np.degrees(rows[:, :3])
    lib_deg = np.column_stack([lib[f"theta_{j}_deg"][1:] for j in ef.JOINTS])
    assert np.abs(fmu_deg - lib_deg).max() < 1e-6
    force, tension = rows[:, 9:11], rows[:, 11:13]
    assert np.allclose(force[-50:], tension[-50:], rtol=0.02, atol=0.01)
    activation = rows[:, 3:5]
    assert np.all(np.diff(activation, axis=0) >= 0) and activation[-1] == pytest.approx([0.03, 0.03], abs=1e-4)


@pytest.mark.parametrize("fmi", VERSIONS)
def test_an_excitation_outside_0_to_1_acts_as_its_end_with_a_warning(fmus, fmi):
    s = Slave(fmus[fmi], start={"drive": "excitation", "stop_at_angle": False}, log=True)
    s.messages()
    s.set({"excitation_FDS": 1.5, "excitation_FDP": -0.2})
    warned = [m for status, m in s.messages() if status == WARNING]
    assert any("excitation_FDS" in m and "outside 0..1" in m for m in warned), warned
    assert any("excitation_FDP" in m and "at 0" in m for m in warned), warned
    over = _run(s, {}, 20)
    s.close()
    ref = Slave(fmus[fmi], start={"drive": "excitation", "stop_at_angle": False})
    at_ends = _run(ref, {"excitation_FDS": 1.0, "excitation_FDP": 0.0}, 20)
    ref.close()
    assert np.array_equal(over, at_ends)


@pytest.mark.parametrize("fmi", VERSIONS)
def test_stimulation_inputs_go_through_the_recruitment_curve(fmus, fmi):
    s = Slave(fmus[fmi], start={"drive": "stimulation", "stop_at_angle": False}, log=True)
    s.messages()
    s.set({"stimulation_FDS": -1.0})
    assert any("acts as 0 mA" in m for status, m in s.messages() if status == WARNING)
    s.set({"stimulation_FDS": 150.0})  # refused: the step is refused until an accepted value
    assert s.step(0.0, 1e-3) != OK
    s.set({"stimulation_FDS": 6.0, "stimulation_FDP": 0.0})
    rows = _run(s, {}, 200)
    s.close()
    stim = fmu_default_params().stimulation
    excitation = recruitment(6.0, stim.threshold_mA, stim.saturation_mA)
    assert rows[-1, 3] == pytest.approx(excitation, rel=1e-3) and rows[-1, 4] == 0.0  # activation_FDS, _FDP
    assert rows[-1, 9] > 0.1 and rows[-1, 10] == 0.0  # only FDS pulls


@pytest.mark.parametrize("fmi", VERSIONS)
def test_a_saved_state_continues_bit_for_bit_in_the_excitation_drive(fmus, fmi):
    s = Slave(fmus[fmi], start={"drive": "excitation", "stop_at_angle": False})
    _run(s, {"excitation_FDS": 0.02, "excitation_FDP": 0.04}, 50)
    state, t = s.get_state(), s.t
    first = _run(s, {"excitation_FDS": 0.05}, 30)
    s.set_state(state)
    s.t = t
    again = _run(s, {"excitation_FDS": 0.05}, 30)
    s.close()
    assert np.array_equal(first, again)


@pytest.mark.parametrize("fmi", VERSIONS)
def test_the_length_drive_reports_the_fibres_but_no_muscle_force(fmus, fmi):
    s = Slave(fmus[fmi], start={"stop_at_angle": False})
    rows = _run(s, {}, 100)
    s.close()
    assert not rows[:, 3:5].any() and not rows[:, 9:11].any()  # activation, muscle force
    assert np.all(np.diff(rows[:, 5:7], axis=0) < 0)  # the fibres shorten with the drive


@pytest.mark.parametrize("fmi", VERSIONS)
def test_a_state_saved_before_the_first_step_continues_bit_for_bit(fmus, fmi):
    s = Slave(fmus[fmi], start={"drive": "excitation", "stop_at_angle": False})
    state = s.get_state()
    first = _run(s, {"excitation_FDS": 0.2, "excitation_FDP": 0.2}, 50)
    s.set_state(state)
    s.t = 0.0
    again = _run(s, {"excitation_FDS": 0.2, "excitation_FDP": 0.2}, 50)
    s.close()
    assert np.array_equal(first, again)


@pytest.mark.parametrize("dt", [5e-3, 10e-3, 20e-3])
def test_the_muscle_drive_does_not_depend_on_the_communication_step(dt):
    from exufinger.cosim.engine import FingerCoSim

    def pip_at_40_ms(step):
        c = FingerCoSim(fmu_default_params(), drive="excitation")
        for tn in PAPER_TENDONS:
            c.set_input(f"excitation_{tn}", 1.0)  # a step: the activation's fastest change
        for k in range(round(0.04 / step)):
            c.do_step(k * step, step)
        return c.outputs["theta_PIP"]

    assert pip_at_40_ms(dt) == pytest.approx(pip_at_40_ms(1e-3), abs=1e-6)
