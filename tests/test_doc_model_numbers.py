"""Measured numbers typed in docs/MODEL.md and docs/MUSCLE.md that no other test computes: each is recomputed
here, cheaply, and looked for in the page as the page types it (helpers.assert_documented), so that a change of
the model that moves one fails here instead of leaving the page stale. Numbers that a test of the model already
computes are asserted there (tests/test_muscle.py, tests/test_stimulation.py, tests/test_joint_limits.py,
tests/test_tendons.py, tests/adversarial/test_plausibility.py)."""

import math

import pytest
from helpers import PAPER_TENDONS, assert_documented

import exufinger as ef
from exufinger.cosim.variables import FMU_NUMERICS
from exufinger.model import muscle as mu
from exufinger.model.build import ROPE_COORDINATE_MASS

TENDON_STRAIN_AT_MAX_FORCE = 0.049
"""OpenSim's De Groote tendon curve: strain at F_max (docs/research/LITERATURE_NOTES.md, section 5)."""


def tendon_stretch_m(muscle, force: float) -> float:
    """Stretch [m] of an elastic tendon of ``muscle`` (a params.Muscle) carrying ``force`` [N], by OpenSim's
    De Groote curve f_T = c1 exp(kT (l~_T - 1)) - c1, c1 = 0.2, kT = ln 6 / 0.049 (f_T(1.049) = 1)."""
    c1, k_t = 0.2, math.log(6.0) / TENDON_STRAIN_AT_MAX_FORCE
    strain = math.log((force / muscle.max_isometric_force + c1) / c1) / k_t
    return strain * muscle.tendon_slack_length


def _law(muscle, **kwargs) -> mu.Musculotendon:
    return mu.Musculotendon(
        max_force=muscle.max_isometric_force,
        optimal_fiber_length=muscle.optimal_fiber_length,
        tendon_slack_length=muscle.tendon_slack_length,
        pennation=math.radians(muscle.pennation_deg),
        max_velocity=muscle.max_contraction_velocity,
        **kwargs,
    )


def test_fibre_damping_stops_a_slack_ropes_end_within_a_fraction_of_a_millisecond():
    """MUSCLE.md, "Fibre damping on lengthening": 'the damping brakes the drive coordinate's 1 g with the time
    constant 1 g v_max l_opt / (beta F_max), 0.14 ms for FDS'; the damping's slope is the model's own."""
    m = ef.default_params().muscle["FDS"]
    law = _law(m, fiber_damping=m.fiber_damping)
    length = m.tendon_slack_length + 1.2 * m.optimal_fiber_length  # a relaxed muscle's length (about 1.2 l_opt)
    dv = 1e-3
    slope = (law.force(0.0, length, dv) - law.force(0.0, length, 0.0)) / dv  # [N s/m]
    tau = ROPE_COORDINATE_MASS / slope
    formula = ROPE_COORDINATE_MASS * m.max_contraction_velocity * m.optimal_fiber_length
    formula /= m.fiber_damping * m.max_isometric_force
    assert tau == pytest.approx(formula, rel=0.02)  # (the pennation's cos^2, 0.99)
    assert tau < 1e-3
    assert ROPE_COORDINATE_MASS == 1e-3
    assert_documented("MUSCLE.md", f"the time constant 1 g v_max l_opt / (beta F_max), {1e3 * tau:.2f} ms for FDS")


def test_the_passive_fibre_force_at_rest_would_count_the_passive_torques_twice(run_cache):
    """MUSCLE.md, "Passive fibre force off by default": 'There f_PE alone would pull with about 5 N (4.8 N) at
    rest': the force along the tendon with passive_fiber on, at the fibre length of fig8-stimulation's start."""
    r = run_cache("fig8-stimulation")
    m = r.params.muscle["FDS"]
    assert not m.passive_fiber  # off by default: the run itself has no passive fibre force
    fiber = r["fiber_length_FDS"][0]
    height = m.optimal_fiber_length * math.sin(math.radians(m.pennation_deg))
    length = m.tendon_slack_length + math.sqrt(fiber**2 - height**2)  # musculotendon length (rigid tendon)
    force = _law(m, passive_fiber=True).force(0.0, length, 0.0)
    assert 1.0 < fiber / m.optimal_fiber_length < 1.6 and 0.0 < force < 0.2 * m.max_isometric_force
    assert_documented("MUSCLE.md", f"would pull with about {force:.0f} N ({force:.1f} N) at rest")


def test_the_rigid_tendon_evidence_at_the_largest_stimulation_force(run_cache):
    """MUSCLE.md, "Rigid tendon": 'at 1.1 N, the largest muscle force of `fig8-stimulation` (FDP, l_TS 0.2935 m),
    an elastic tendon would stretch by 0.64 mm', and in "The stimulation scenarios": 'With the small forces of
    stimulation, about 1 N'."""
    r = run_cache("fig8-stimulation")
    peaks = {tn: r[f"muscle_force_{tn}"].max() for tn in PAPER_TENDONS}
    tn = max(peaks, key=peaks.get)
    m = r.params.muscle[tn]
    stretch = tendon_stretch_m(m, peaks[tn])
    assert stretch < 0.02 * m.optimal_fiber_length
    assert_documented(
        "MUSCLE.md",
        f"at {peaks[tn]:.1f} N, the largest muscle force of `fig8-stimulation` "
        f"({tn}, l_TS {m.tendon_slack_length:g} m), "
        f"an elastic tendon would stretch by {1e3 * stretch:.2f} mm;",
        f"With the small forces of stimulation, about {peaks[tn]:.0f} N,",
    )


def test_the_rigid_tendon_evidence_at_a_held_excitation():
    """MUSCLE.md, "Rigid tendon": 'at 2.8 N, the tension with which an excitation of 0.05 holds the finger at its
    DIP end after 0.5 s (a run with the FMU's numerics), it would stretch by 1.6 mm'."""
    excitation, t_end = 0.05, 0.5
    r = ef.simulate(
        "fig6-passive",
        overrides={
            **FMU_NUMERICS,
            "drive.mode": "excitation",
            **{f"drive.{tn}": [[0.0, excitation]] for tn in PAPER_TENDONS},
            "simulation.t_end": t_end,
            "simulation.stop_angle_deg": 180.0,
        },
    )
    assert r.stop_reason == "t_end" and r.time[-1] == pytest.approx(t_end)
    dip_end = r.params.joint_limits.joint("DIP").flexion_deg
    assert abs(r["theta_DIP_deg"][-1] - dip_end) < 0.1  # held at the DIP's flexion end
    tensions = {tn: r[f"tension_{tn}"][-1] for tn in PAPER_TENDONS}
    tn = max(tensions, key=tensions.get)
    m = r.params.muscle[tn]
    stretch = tendon_stretch_m(m, tensions[tn])
    assert stretch < 0.02 * m.optimal_fiber_length
    assert_documented(
        "MUSCLE.md",
        f"at {tensions[tn]:.1f} N, the tension with which an excitation of {excitation:g} holds the finger at its DIP "
        f"end after {t_end:g} s (a run with the FMU's numerics), it would stretch by {1e3 * stretch:.1f} mm.",
    )


def test_the_rigid_tendon_limitation_near_max_force():
    """MUSCLE.md, "Rigid tendon": 'near F_max the stretch reaches about 13 mm, 16 % of l_opt', 'Both are below 2 %
    of l_opt (83.5 mm)' and 'l_TS/l_opt > 1 (here 3.3 for FDS and 3.9 for FDP)'."""
    muscles = ef.default_params().muscle
    fds = muscles["FDS"]
    stretch = tendon_stretch_m(fds, fds.max_isometric_force)
    assert stretch == pytest.approx(TENDON_STRAIN_AT_MAX_FORCE * fds.tendon_slack_length)
    ratios = [muscles[tn].tendon_slack_length / muscles[tn].optimal_fiber_length for tn in PAPER_TENDONS]
    assert min(ratios) > 1.0
    assert_documented(
        "MUSCLE.md",
        f"near F_max the stretch reaches about {1e3 * stretch:.0f} mm, "
        f"{100 * stretch / fds.optimal_fiber_length:.0f} % of l_opt",
        f"below 2 % of l_opt ({1e3 * fds.optimal_fiber_length:g} mm)",
        f"(here {ratios[0]:.1f} for FDS and {ratios[1]:.1f} for FDP)",
    )


def test_the_muscle_architecture_on_the_page_is_the_packaged_one():
    """MUSCLE.md, "Architecture": 'F_max 61.24 / 68.27 N, l_opt 83.5 / 74.9 mm, l_TS 275 / 293.5 mm, pennation 6 / 7
    deg', which the numbers above are computed from."""
    m = [ef.default_params().muscle[tn] for tn in PAPER_TENDONS]
    assert_documented(
        "MUSCLE.md",
        f"F_max {m[0].max_isometric_force:g} / {m[1].max_isometric_force:g} N, "
        f"l_opt {1e3 * m[0].optimal_fiber_length:g} / {1e3 * m[1].optimal_fiber_length:g} mm, "
        f"l_TS {1e3 * m[0].tendon_slack_length:g} / {1e3 * m[1].tendon_slack_length:g} mm, "
        f"pennation {m[0].pennation_deg:g} / {m[1].pennation_deg:g} deg",
        f"v_max is {m[0].max_contraction_velocity:g} l_opt/s",
    )
    assert m[0].max_contraction_velocity == m[1].max_contraction_velocity
