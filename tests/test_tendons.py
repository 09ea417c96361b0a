"""Tendons as data: the tendon tables of the parameters drive the model, the signals, the drawings and the FMU;
the physiological preset's extensor (EDC) extends the finger; bad tendon tables are refused by name."""

import math

import numpy as np
import pytest
from helpers import PAPER_TENDONS, assert_documented

import exufinger as ef
from exufinger.cosim.instance import FmuCore
from exufinger.cosim.variables import FMU_TENDONS, fmu_default_params
from exufinger.model import kinematics, routing
from exufinger.model.ropes import MomentArmRopes
from exufinger.params import SEGMENTS, ParameterError, from_dict, to_dict
from exufinger.simulation import scenarios

PHYSIOLOGICAL = ef.default_params("physiological")


def test_the_presets_tendons():
    assert ef.default_params().tendons == PAPER_TENDONS
    assert PHYSIOLOGICAL.tendons == ("FDS", "FDP", "EDC")
    edc = PHYSIOLOGICAL.tendon["EDC"]
    assert (edc.side, edc.length_drive, edc.crossed(), edc.insertion()) == ("dorsal", "free", ef.JOINTS, "distal")
    assert edc.flexion_arms() == tuple(-edc.moment_arm[j] for j in ef.JOINTS)  # pulling it in extends
    fds = PHYSIOLOGICAL.tendon["FDS"]
    assert (fds.crossed(), fds.insertion(), fds.flexion_arms()[2]) == (("MCP", "PIP"), "middle", 0.0)
    assert FMU_TENDONS == ("FDS", "FDP", "EDC")


def _with_second_flexor() -> ef.Params:
    """The paper preset with a third tendon FDX: FDP's copy with a 20 % larger DIP arm, shortened faster."""
    data = to_dict(ef.default_params())
    fdx = dict(data["tendon"]["FDP"], speed=0.05)
    fdx["moment_arm"] = dict(fdx["moment_arm"], DIP=1.2 * fdx["moment_arm"]["DIP"])
    data["tendon"]["FDX"] = fdx
    return from_dict(data)


def test_a_tendon_added_in_the_parameters_is_simulated_recorded_and_drawn(tmp_path):
    from exufinger.visual import draw_posture

    params = _with_second_flexor()
    r = ef.run_params(params, "custom")
    assert r.tendons == ("FDS", "FDP", "FDX") and r.stop_reason == "stop_angle"
    assert r["tension_FDX"].max() > 0.1 and r.summary()["max_tension_N"]["FDX"] > 0.1
    assert ef.SIGNAL_UNITS["tension_FDX"] == "N" and ef.SIGNAL_UNITS["fiber_length_FDX"] == "m"
    base = ef.run_params(ef.default_params(), "custom")
    assert r.t_stop < base.t_stop  # a third rope pulling: the stop angle comes sooner
    ax = draw_posture(r, [0.3, 0.5, 0.4])
    assert "FDX" in [t.get_text() for t in ax.get_legend().get_texts()]
    csv = r.to_csv(tmp_path / "r.csv")
    assert "tension_FDX [N]" in csv.read_text().splitlines()[0]


def test_the_fmu_refuses_a_tendon_its_registry_lacks():
    with pytest.raises(ParameterError, match=r"tendon\.FDX: the FMU has variables for the tendons FDS, FDP, EDC only"):
        FmuCore(_with_second_flexor())


@pytest.mark.parametrize(
    "override, fragment",
    [
        ({"tendon.FDS.moment_arm": {"PIP": 0.008}}, "tendon.FDS.moment_arm = {'PIP': 0.008}: expected the joints"),
        ({"tendon.FDS.moment_arm": {"MCP": 0.01, "DIP": 0.005}}, "expected the joints it crosses, from the MCP on"),
        ({"tendon.FDS.moment_arm": {"MCP": 0.01, "PIP": 0.008, "TIP": 0.001}}, "expected the joints it crosses"),
        ({"tendon.FDS.side": "lateral"}, "tendon.FDS.side = 'lateral': not one of palmar, dorsal"),
        ({"tendon.FDS.length_drive": "held"}, "tendon.FDS.length_drive = 'held': not one of shortened, free"),
        ({"tendon": {}}, "tendon: no tendon (the model needs at least one)"),
        ({"drive.mode": "excitation", "muscle": {"FDS": None}}, "muscle.FDS: expected a table, got None"),
    ],
)
def test_bad_tendon_tables_are_refused_by_name(override, fragment):
    with pytest.raises(ParameterError) as info:
        ef.with_overrides(ef.default_params(), override)
    assert any(fragment in p for p in info.value.problems), info.value.problems


def test_tables_for_tendons_the_parameters_lack_are_refused():
    data = to_dict(ef.default_params())
    data["drive"]["EDC"] = [[0.0, 1.0]]
    with pytest.raises(ParameterError, match=r"drive\.EDC: no tendon EDC \(tendons: FDS, FDP\)"):
        from_dict(data)
    data = to_dict(PHYSIOLOGICAL)
    del data["muscle"]["EDC"]
    from_dict(data)  # a tendon without a muscle is fine outside the muscle drives ...
    data["drive"]["mode"] = "excitation"
    with pytest.raises(ParameterError, match=r"muscle\.EDC: missing \(drive\.mode = 'excitation' pulls every"):
        from_dict(data)
    data = to_dict(ef.default_params())
    data["tendon"]["F-1"] = data["tendon"]["FDS"]
    with pytest.raises(ParameterError, match=r"tendon\.F-1: not a tendon name"):
        from_dict(data)


def test_a_dorsal_rope_lengthens_by_its_arms_and_pulls_toward_extension():
    params = ef.with_overrides(PHYSIOLOGICAL, {"simulation.rope_model": "moment_arm"})
    theta0 = np.radians(params.initial.angles_deg())
    lengths = {t: routing.reeving(params, t, theta0).length for t in ("FDS", "FDP")}
    arms = params.tendon["EDC"].moment_arm
    lengths["EDC"] = routing.straight_length(params, "EDC") + sum(arms[j] * a for j, a in zip(ef.JOINTS, theta0))
    phi = kinematics.segment_poses(params, theta0)
    ropes = MomentArmRopes(params, [phi[s][1] for s in SEGMENTS[1:]], theta0, lengths)
    assert ropes.tendons == params.tendons
    flexed = theta0 + np.radians([10.0, 20.0, 5.0])
    grown = ropes.length("EDC", flexed) - ropes.length("EDC", theta0)
    assert grown == pytest.approx(sum(arms[j] * d for j, d in zip(ef.JOINTS, np.radians([10.0, 20.0, 5.0]))))
    # a taut extensor alone: the generalized forces on the rotations are the tension on the length gradient
    q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.001]  # EDC's drive coordinate pulled in by 1 mm (FDS, FDP slack)
    forces = ropes.generalized_forces(q, [0.0] * 6)
    tension = -forces[5]
    assert tension > 1.0 and abs(forces[3]) < 1e-4 and abs(forces[4]) < 1e-4
    # -F dL/dphi with theta = (-phi0, phi0 - phi1, phi1 - phi2): on the distal phalanx +F r_DIP, a torque
    # about +z, which extends the DIP (flexion is about -z)
    # (the slack flexors carry their 1e-5 N of regularization force in compression: abs 1e-6 N m)
    assert forces[0] == pytest.approx(tension * (arms["MCP"] - arms["PIP"]), abs=1e-6)
    assert forces[1] == pytest.approx(tension * (arms["PIP"] - arms["DIP"]), abs=1e-6)
    assert forces[2] == pytest.approx(tension * arms["DIP"], abs=1e-6)


def test_rope_models_mix_when_the_palmar_ropes_are_reeving_systems():
    model = ef.build_model(ef.with_overrides(PHYSIOLOGICAL, {"simulation.rope_model": "reeving"}))
    assert set(model.ropes) == {"FDS", "FDP"} and model.moment_arm_ropes.tendons == ("EDC",)
    assert set(model.initial_path_length) == set(PHYSIOLOGICAL.tendons)


def test_a_free_extensor_leaves_the_length_drive_runs_as_they_were():
    """The physiological preset's EDC is free in the length drive: Fig. 6 with it is Fig. 6 without it to
    5e-4 deg (docs/MODEL.md "Extensor")."""
    data = to_dict(PHYSIOLOGICAL)
    for table in ("tendon", "muscle", "drive"):
        del data[table]["EDC"]
    without = ef.simulate("fig6-passive", params=from_dict(data))
    with_edc = ef.simulate("fig6-passive", params=PHYSIOLOGICAL)
    assert with_edc.t_stop == without.t_stop
    for j in ef.JOINTS:
        assert np.abs(with_edc[f"theta_{j}_deg"] - without[f"theta_{j}_deg"]).max() < 5e-4
    assert_documented("MODEL.md", "the Fig. 6 run then changes by less than 5e-4 deg")
    assert with_edc["tension_EDC"].max() < 0.05  # only the drive coordinate's inertia


def test_flex_extend_flexes_with_the_flexors_and_extends_with_the_extensor():
    r = ef.simulate("flex-extend")  # the physiological preset by default
    assert scenarios.get("flex-extend").preset == "physiological" and r.tendons == ("FDS", "FDP", "EDC")
    rest = {j: float(r[f"theta_{j}_deg"][0]) for j in ef.JOINTS}
    flexed = {j: r.at(f"theta_{j}_deg", 1.0) for j in ef.JOINTS}
    end = {j: float(r[f"theta_{j}_deg"][-1]) for j in ef.JOINTS}
    assert flexed["MCP"] > rest["MCP"] + 15.0 and flexed["PIP"] > rest["PIP"] + 8.0
    assert end["MCP"] < rest["MCP"] - 3.0 and end["PIP"] < rest["PIP"] - 2.0  # extended past the relaxed posture
    assert r.at("tension_EDC", 1.0) < 0.01 and r["tension_EDC"][-1] == pytest.approx(1.5, abs=0.02)
    with pytest.raises(ParameterError, match="no dorsal tendon"):
        ef.simulate("flex-extend", params=ef.default_params())


def test_the_extensor_in_the_fmu_and_inert_extensor_variables_without_it():
    core = FmuCore(fmu_default_params("physiological"))
    assert core.absent == ()
    core.set("drive", "force")
    core.exit_initialization_mode()
    for k in range(200):
        core.set("force_EDC", 1.5)
        core.do_step(k * 1e-3, 1e-3)
    assert core.get("tension_EDC") == pytest.approx(1.5, abs=0.02) and math.degrees(core.get("theta_MCP")) < 12.0
    paper = FmuCore()
    assert paper.absent == ("EDC",) and paper.get("tendon.EDC.speed") == 0.0
    paper.set("force_EDC", 3.0)  # ignored: no such tendon
    paper.set("tendon.EDC.speed", 0.0)
    with pytest.raises(ValueError, match="this FMU's parameters have no EDC tendon"):
        paper.set("tendon.EDC.speed", 0.1)
    paper.exit_initialization_mode()
    paper.do_step(0.0, 1e-3)
    assert paper.get("tension_EDC") == 0.0 and paper.get("slack_EDC") is False and paper.get("activation_EDC") == 0.0


def test_a_drive_csv_may_command_the_extensor(tmp_path):
    from exufinger.params import drive_tables_from_csv

    f = tmp_path / "d.csv"
    f.write_text("time,EDC\n0,0\n0.2,1.0\n")
    tables = drive_tables_from_csv(f)
    assert tables == {"drive.EDC": [[0.0, 0.0], [0.2, 1.0]]}
    p = ef.with_overrides(PHYSIOLOGICAL, {"drive.mode": "force", **tables})
    assert p.drive.table("EDC") == ((0.0, 0.0), (0.2, 1.0)) and p.drive.table("FDS") == ((0.0, 0.0),)


def test_signal_units_is_a_mapping_of_the_templates_that_answers_any_tendon():
    table = dict(ef.SIGNAL_UNITS)  # iteration and lookup agree
    assert (
        table["tension_<tendon>"] == "N" and table["theta_<joint>_deg"] == "deg" and len(table) == len(ef.SIGNAL_UNITS)
    )
    assert ef.SIGNAL_UNITS["tension_EDC"] == "N" and "fiber_velocity_FDX" in ef.SIGNAL_UNITS
    assert "tension_" not in ef.SIGNAL_UNITS and "theta_TIP" not in ef.SIGNAL_UNITS


@pytest.mark.parametrize("name", ["mode", "tables"])
def test_the_drive_tables_own_keys_are_no_tendon_names(name):
    data = to_dict(ef.default_params())
    data["tendon"][name] = data["tendon"]["FDS"]
    with pytest.raises(ParameterError, match=rf"tendon\.{name}: not a tendon name"):
        from_dict(data)
    data = to_dict(ef.default_params())
    data["drive"]["tables"] = {"FDS": [[0.0, 1.0]]}  # not a way around the per-tendon keys: refused, not dropped
    with pytest.raises(ParameterError, match=r"drive\.tables: no tendon tables"):
        from_dict(data)


def test_moment_arms_cover_every_tendon_with_or_without_literature(tmp_path):
    from exufinger.cli.app import main
    from exufinger.studies.moment_arms import table

    data = table(_with_second_flexor())
    assert set(data["moment_arm_mm"]) == {"FDS", "FDP", "FDX"}
    assert data["check"]["FDX"]["DIP"]["status"] == "no literature" and data["check"]["FDX"]["DIP"]["inside"] is None
    # the physiological preset's extensor, with its own literature sources, plotted and written
    assert main(["moment-arms", "--preset", "physiological", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "moment_arms.png").read_bytes()[:4] == b"\x89PNG"
    edc = table(PHYSIOLOGICAL)["check"]["EDC"]
    assert all(edc[j]["status"] == "inside" for j in ef.JOINTS), edc


def test_a_sweep_of_an_extensor_scenario_starts_from_its_preset(tmp_path, capsys):
    from exufinger.cli.app import main

    args = ["sweep", "flex-extend", "--grid", "tendon.EDC.moment_arm.MCP=0.006,0.008", "--workers", "1"]
    assert main([*args, "--out", str(tmp_path), "--json"]) == 0
    import json

    rows = json.loads(capsys.readouterr().out)["rows"]
    assert [r["tendon.EDC.moment_arm.MCP"] for r in rows] == [0.006, 0.008] and not any(r["error"] for r in rows)
    assert rows[1]["change_MCP_deg"] < rows[0]["change_MCP_deg"]  # a larger extensor arm extends the MCP more
