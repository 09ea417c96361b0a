"""States no finger can be in end a run with an error that says why, never with a summary: a joint faster than
any finger joint, a rope tension no tendon can carry, a stop angle passed far within one sample, or (with
the joint ranges) a joint pressed far past its range. The paper's runs stay far inside."""

import math
import re
import subprocess
import sys

import numpy as np
import pytest
from helpers import PAPER_TENDONS, assert_documented

import exufinger as ef
from exufinger.simulation import scenarios
from exufinger.simulation.runner import MAX_JOINT_RATE_DEG_S, MAX_TENSION_N, RANGE_MARGIN_DEG


def cli(*args):
    proc = subprocess.run([sys.executable, "-m", "exufinger", *args], capture_output=True, text=True, timeout=120)
    return proc.returncode, proc.stdout, proc.stderr


def test_a_drive_no_finger_can_follow_is_an_error_not_a_summary():
    # 1 m/s of FDS shortening into a rope damped with 1e6 N s: it used to stop "at the stop angle" after 1 ms
    # with the MCP at 343.7 deg and 4 MN of tension, exit 0
    code, out, err = cli(
        "run", "fig6-passive", "--set", "rope.axial_damping=1e6", "--set", "tendon.FDS.speed=1", "--json"
    )
    assert code == 3 and out == "", out
    assert "tendon FDS: tension" in err and "more than a tendon can carry" in err, err
    assert len(err.strip().splitlines()) == 1
    t = float(re.search(r"at t = ([0-9.]+) s", err).group(1))
    assert t == 0.0  # at the first sample
    assert_documented("MODEL.md", f"--set tendon.FDS.speed=1` ends at t = {t:g} on the tension bound")


def test_a_stop_angle_passed_far_within_one_sample_is_an_error():
    # 0.1 s output samples: the PIP passes 80 deg by almost 10 deg between two samples; the stop time and
    # posture would be off by a whole sample
    code, out, err = cli("run", "fig6-passive", "--set", "simulation.output_interval=0.1", "--json")
    assert code == 3 and out == "", out
    assert "PIP passed the stop angle (80 deg) by" in err and "output_interval" in err, err
    assert len(err.strip().splitlines()) == 1


def test_a_tendon_pulled_against_a_locked_finger_is_refused_at_the_tension_bound():
    # 0.2 m/s of both tendons with no stop before 179 deg: the finger curls up and the ropes pull on
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate(
            "fig6-passive",
            overrides={
                "tendon.FDS.speed": 0.2,
                "tendon.FDP.speed": 0.2,
                "simulation.stop_angle_deg": 179.0,
                "simulation.t_end": 0.5,
            },
        )
    e = info.value
    assert "more than a tendon can carry" in str(e) and e.where in PAPER_TENDONS and e.time > 0.0, str(e)
    # the refused value is the one above the bound; the partial result ends with the last valid sample
    refused = float(re.search(r"tension ([0-9.e+]+) N", str(e)).group(1))
    assert refused > MAX_TENSION_N and e.partial is not None and e.partial.t_stop < e.time


def test_an_fmu_force_input_above_the_tension_bound_is_refused(fmus):
    from fmi_slave import ERROR, OK, Slave

    s = Slave(fmus[2], log=True, start={"drive": "force"})
    s.set({"force_FDS": 1e7})
    messages = [m for status, m in s.messages() if status == ERROR]
    assert any("force_FDS = 10000000.0: more than a tendon can carry" in m for m in messages), messages
    assert s.step(0.0, 1e-3) != OK  # refused until the input is set to an accepted value
    s.set({"force_FDS": 2.0})
    assert s.step(0.0, 1e-3) == OK
    s.close()


def test_a_joint_pressed_far_past_its_range_is_an_error():
    # a limit ten thousand times softer lets the 2 s drive press the MCP far past its 90 deg end
    with pytest.raises(ef.SimulationError) as info:
        ef.simulate(
            "fig6-passive",
            overrides={
                "simulation.stop_angle_deg": 180.0,
                "simulation.t_end": 2.0,
                "joint_limits.stiffness": 1.0,
                "simulation.user_functions": "symbolic",
                "simulation.rope_model": "moment_arm",
            },
        )
    e = info.value
    assert "a posture no finger can take" in str(e) and "past its flexion end" in str(e), str(e)
    assert e.where in ef.JOINTS and e.partial is not None
    end = e.partial.params.joint_limits.joint(e.where).flexion_deg
    angle = float(re.search(rf"{e.where} at ([0-9.-]+) deg", str(e)).group(1))
    assert angle >= end + RANGE_MARGIN_DEG - 0.05 and e.partial.t_stop < e.time  # refused at the margin (1 decimal)


def peak_rate_deg_s(r: ef.Result) -> float:
    """The fastest joint rate [deg/s] of a run, from the change between samples."""
    return max(np.abs(np.diff(r[f"theta_{j}_deg"])).max() / r.params.simulation.output_interval for j in ef.JOINTS)


@pytest.mark.parametrize("name", scenarios.names("reproduction"))
def test_every_paper_run_is_far_inside_the_plausible_states(run_cache, name):
    r = run_cache(name)
    assert peak_rate_deg_s(r) < MAX_JOINT_RATE_DEG_S / 10
    assert max(r[f"tension_{tn}"].max() for tn in r.tendons) < MAX_TENSION_N / 100


PAPER_TENSION_BOUND_N = 5.0
"""The bound docs/MODEL.md gives for the rope tensions of the paper's runs."""


def test_the_margins_to_the_papers_runs_are_the_documented_ones(run_cache):
    """docs/MODEL.md, "Plausibility": '(10,000 deg/s, 30 times the fastest paper run, 327 deg/s in Fig. 5)' and
    '(1 kN; the paper's runs stay below 5 N)'."""
    runs = {name: run_cache(name) for name in scenarios.names("reproduction")}
    rates = {name: peak_rate_deg_s(r) for name, r in runs.items()}
    fastest = max(rates, key=rates.get)
    assert fastest == "fig5-no-passive"
    tension = max(r[f"tension_{tn}"].max() for r in runs.values() for tn in r.tendons)
    assert tension < PAPER_TENSION_BOUND_N
    assert_documented(
        "MODEL.md",
        f"{MAX_JOINT_RATE_DEG_S:,.0f} deg/s, {int(MAX_JOINT_RATE_DEG_S // rates[fastest])} times the fastest paper "
        f"run, {rates[fastest]:.0f} deg/s in Fig. 5)",
        f"the paper's runs stay below {PAPER_TENSION_BOUND_N:g} N",
    )


def test_an_fmu_fed_an_impossible_force_ends_in_its_error_state(fmus):
    from fmi_slave import DISCARD, ERROR, Slave

    s = Slave(fmus[2], log=True, start={"drive": "force"})
    s.set({"force_FDS": 500.0, "force_FDP": 500.0})  # 0.5 kN in each tendon as a step: the PIP whips round
    statuses = [s.step(k * 1e-3, 1e-3) for k in range(20)]
    failed = [status for status in statuses if status != 0]
    assert failed and failed[0] == DISCARD
    messages = [m for status, m in s.messages() if status == ERROR]
    assert any("faster than any finger joint" in m or "a posture no finger can take" in m for m in messages), messages
    assert math.isfinite(s.value("theta_PIP"))
    s.close()
