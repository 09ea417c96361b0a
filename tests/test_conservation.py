"""Energy and rope-length bookkeeping of the Exudyn model.

- Passive torques off, undamped ropes held at fixed length, no numerical damping: kinetic plus rope
  strain energy is conserved.
- Everything on: the work the ropes do on the finger equals the change of kinetic energy plus the
  energy the passive torques took out (static, damping and delayed-stiffness parts).
- The Fig. 6 run: once a rope is taut its excursion is the prescribed shortening minus the slack, up to
  the rope's elastic stretch, which is negligible (an "inelastic" rope).

Measured numbers are printed (run with -s) and asserted as docs/VERIFICATION.md types them. Every run is on the
reference numerics (fixed steps: the bookkeeping integrates every step; the reeving ropes' own geometry).
"""

import exudyn as exu
import numpy as np
import pytest
import reference
from helpers import PAPER_TENDONS, assert_documented, sci

import exufinger as ef
from exufinger.model import passive
from exufinger.model.kinematics import segment_poses, to_world
from exufinger.params import SEGMENTS

CONSERVATION_TOLERANCE = 1e-3
"""Relative drift of kinetic + strain energy allowed with step 1e-5 s and spectral radius 1."""
BALANCE_TOLERANCE = 1e-3
"""Work-balance residual allowed, relative to the rope work, at the default step."""


def kinetic_energy(model: ef.FingerModel) -> float:
    """Sum over the phalanges of m v^2 / 2 + I omega^2 / 2 [J], from Exudyn's node velocities."""
    T = 0.0
    for s in SEGMENTS[1:]:
        seg = model.params.segment.phalanx(s)
        v = np.array(model.mbs.GetNodeOutput(model.nodes[s], exu.OutputVariableType.Velocity))
        w = np.array(model.mbs.GetNodeOutput(model.nodes[s], exu.OutputVariableType.AngularVelocity))
        T += 0.5 * seg.mass * float(v @ v) + 0.5 * seg.inertia * float(w @ w)
    return T


def set_initial_joint_rates(model: ef.FingerModel, omega) -> None:
    """Start the bodies with joint rates ``omega`` (MCP, PIP, DIP) [rad/s] at the initial posture."""
    p = model.params
    poses = segment_poses(p, np.radians(p.initial.angles_deg()))
    sd = model.mbs.systemData
    v = np.array(sd.GetODE2Coordinates_t(exu.ConfigurationType.Initial))
    for k, s in enumerate(SEGMENTS[1:]):
        com = to_world(poses[s], (p.segment.phalanx(s).com, 0.0))
        vel = np.zeros(2)
        for i in range(k + 1):  # flexing joint i turns phalanx k about the joint centre: -z x r
            r = com - poses[SEGMENTS[i + 1]][0]
            vel += omega[i] * np.array([r[1], -r[0]])
        n = model.mbs.GetNodeODE2Index(model.nodes[s])
        v[n : n + 3] = [vel[0], vel[1], -sum(omega[: k + 1])]
    sd.SetODE2Coordinates_t(v, exu.ConfigurationType.Initial)


def test_energy_conserved_without_passive_torque_and_rope_damping():
    params = ef.scenario_params(
        "fig5-no-passive",
        overrides={
            **ef.NUMERICS["reference"],
            "rope.axial_damping": 0.0,
            "tendon.FDS.slack": 0.0,
            "tendon.FDP.slack": 0.0,
            "tendon.FDS.speed": 0.0,
            "tendon.FDP.speed": 0.0,
            "simulation.spectral_radius": 1.0,
            "simulation.step": 1e-5,
            "simulation.output_interval": 1e-4,
        },
    )
    model = ef.build_model(params)  # drive speeds 0: the ropes keep their length
    set_initial_joint_rates(model, [-1.0, -2.0, -3.0])  # thrown into extension, against the ropes
    rope = reference.Rope({"params": ef.to_dict(params)})  # its potential, including the tanh regularisation
    stepper = ef.Stepper(model)
    E, V = [], []
    for k in range(501):
        t = k * 1e-4
        stepper.advance(t)
        v = sum(rope.strain_energy(model.rope_length(tn), model.rope_rest_length(tn, t)) for tn in PAPER_TENDONS)
        E.append(kinetic_energy(model) + v)
        V.append(v)
    stepper.finalize()
    E, V = np.array(E), np.array(V)
    drift = np.abs(E - E[0]).max() / E[0]
    print(
        f"\nconservation: E0 = {E[0]:.4e} J, rope strain energy up to {V.max() / E[0]:.0%} of it, "
        f"max relative drift {drift:.2e} over 50 ms"
    )
    assert V.max() > 0.2 * E[0]  # the ropes did store a large part of the energy
    assert drift < CONSERVATION_TOLERANCE
    assert_documented(
        "VERIFICATION.md",
        f"max drift {sci(drift, 3)} of E0 = {sci(E[0], 3)} J; the ropes held up to {100 * V.max() / E[0]:.0f} % of E0",
    )


def work_balance(name: str, t_end: float) -> dict[str, float]:
    """Integrate (trapezoidal rule, every step) the work of the ropes on the finger, int -F dL/dt dt, and of
    the passive torques, int tau . omega dt, split into the static, damping and delayed-stiffness terms."""
    params = ef.scenario_params(name, ef.with_numerics(ef.default_params(), "reference"))
    h = params.simulation.step
    model = ef.build_model(params)
    stepper = ef.Stepper(model)
    pas = params.passive
    rows = []
    for k in range(int(round(t_end / h)) + 1):
        t = k * h
        stepper.advance(t)
        theta, omega = model.joint_state()
        rope_power = sum(
            -model.rope_tension(tn)
            * float(model.mbs.GetObjectOutput(model.ropes[tn], exu.OutputVariableType.VelocityLocal))
            for tn in PAPER_TENDONS
        )
        tau = model.passive_torques(t)
        static = (
            np.array(
                [
                    pas.joint(j).scale
                    * passive.static_torque(pas, j, passive.static_arguments(pas, theta)[ef.JOINTS.index(j)])
                    for j in ef.JOINTS
                ]
            )
            if pas.enabled
            else np.zeros(3)
        )
        damping = (
            np.array([-pas.joint(j).scale * pas.joint(j).damping * omega[i] for i, j in enumerate(ef.JOINTS)])
            if pas.enabled
            else np.zeros(3)
        )
        rows.append(
            [t, kinetic_energy(model), rope_power, float(tau @ omega), float(static @ omega), float(damping @ omega)]
        )
    stepper.finalize()
    a = np.array(rows)

    def integral(column):
        return float(np.sum(0.5 * (a[1:, column] + a[:-1, column]) * np.diff(a[:, 0])))

    out = {
        "kinetic_change": a[-1, 1] - a[0, 1],
        "rope_work": integral(2),
        "passive_work": integral(3),
        "static_work": integral(4),
        "damping_work": integral(5),
    }
    out["history_work"] = out["passive_work"] - out["static_work"] - out["damping_work"]
    out["residual"] = out["rope_work"] + out["passive_work"] - out["kinetic_change"]
    return out


@pytest.mark.parametrize("name, t_end", [("fig6-passive", 0.55), ("fig5-no-passive", 0.24)])
def test_rope_work_equals_kinetic_plus_passive_energy(name, t_end):
    b = work_balance(name, t_end)
    rel = abs(b["residual"]) / b["rope_work"]
    print(
        f"\n{name} over {t_end} s: rope work {b['rope_work']:.5e} J = kinetic {b['kinetic_change']:.5e} J "
        f"+ taken by passive torques {-b['passive_work']:.5e} J (static {-b['static_work']:.5e}, damping "
        f"{-b['damping_work']:.5e}, delayed stiffness {-b['history_work']:.5e}); residual {b['residual']:.2e} J "
        f"({rel:.1e} of the rope work)"
    )
    assert b["rope_work"] > 0
    if name == "fig6-passive":
        assert b["damping_work"] < 0 < -b["passive_work"]
        work = (
            f"rope work on the finger int -F dL/dt dt = {sci(b['rope_work'], 6)} J against kinetic energy "
            f"{sci(b['kinetic_change'], 4)} J + energy taken by the passive torques {sci(-b['passive_work'], 6)} J "
            f"(static part {sci(-b['static_work'], 6)}, damping {sci(-b['damping_work'], 6)}, delayed-stiffness "
            f"term {sci(-b['history_work'], 6)}"
        )
    else:
        work = f"rope work {sci(b['rope_work'], 6)} J = kinetic energy {sci(b['kinetic_change'], 6)} J"
    assert rel < BALANCE_TOLERANCE
    assert_documented("VERIFICATION.md", work, f"residual {sci(b['residual'], 3)} J = {sci(rel, 2)} of the rope work")


def test_fig6_excursion_is_shortening_minus_slack(reference_cache):
    """Inelastic rope: from 20 ms after the take-up (a transient in which the rope damping carries part of the
    force; its time constant is DA/EA = 3 ms), excursion = shortening - slack - T*L/EA to 0.5 um, and the stretch
    T*L/EA is below 1 % of the excursion; before it the rope is longer than its path (excursion >=
    shortening - slack)."""
    r = reference_cache("fig6-passive")
    p = r.params
    for tn in PAPER_TENDONS:
        slack = p.tendon.get(tn).slack
        excursion, shortening = r[f"excursion_{tn}"], r[f"shortening_{tn}"]
        tension, length = r[f"tension_{tn}"], r[f"path_length_{tn}"]
        budget = p.tendon.get(tn).speed * r.t_stop - slack
        stretch = np.maximum(tension, 0.0) * length / p.rope.axial_stiffness
        taut = tension > 1e-3
        first = int(np.argmax(taut))
        assert taut[first:].all(), f"{tn} went slack again after the take-up"
        gap = shortening - slack - excursion - stretch
        settled = first + int(round(0.020 / p.simulation.output_interval))
        print(
            f"\nfig6 {tn}: taut from t = {r.time[first] * 1e3:.0f} ms; excursion at the stop "
            f"{excursion[-1] * 1e3:.3f} mm = speed x t - slack "
            f"{budget * 1e3:.3f} mm - stretch {stretch[-1] * 1e6:.2f} um; "
            f"max |gap| from 20 ms after take-up {np.abs(gap[settled:]).max() * 1e6:.3f} um"
        )
        assert np.abs(gap[settled:]).max() < 0.5e-6
        assert stretch.max() < 0.01 * excursion[-1]
        assert np.all(excursion[:first] >= shortening[:first] - slack - 1e-7)
        assert shortening[-1] == pytest.approx(p.tendon.get(tn).speed * r.t_stop, rel=1e-9)
        assert_documented(
            "VERIFICATION.md",
            f"| {tn} | {r.time[first] * 1e3:.0f} ms | {excursion[-1] * 1e3:.3f} mm | {budget * 1e3:.3f} mm | "
            f"{stretch[-1] * 1e6:.2f} um | {np.abs(gap[settled:]).max() * 1e6:.3f} um |",
        )
        if tn == "FDS":
            assert_documented(
                "VERIFICATION.md", f"slack until {r.time[first] * 1e3:.0f} ms of the {r.t_stop * 1e3:.0f} ms run"
            )
