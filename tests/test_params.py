"""Parameter layer: defaults, round trips, overrides and validation messages."""

import json
import math

import pytest

import exufinger as ef
from exufinger.params import ParameterError, from_dict, load_params, parse_overrides, to_dict, to_toml, with_overrides


def test_defaults_carry_paper_values():
    p = ef.default_params()
    assert p.segment.proximal.length == pytest.approx(0.049)
    assert p.segment.middle.mass == pytest.approx(0.0063)
    assert p.segment.distal.inertia == pytest.approx(2.0e-7)  # 2.0 g cm^2
    assert p.tendon["FDS"].speed == pytest.approx(0.034)
    assert p.tendon["FDP"].speed == pytest.approx(1.2 * 0.034)  # 20 % faster
    assert p.tendon["FDS"].slack == pytest.approx(0.0003)
    assert p.passive.PIP.static == (0.056, 0.016, -0.132, 0.015)
    assert p.passive.MCP.damping == pytest.approx(0.0142)
    assert p.initial.angles_deg() == (14.0, 7.0, 7.0)
    assert "Kamper" in p.citation


def test_params_are_frozen():
    p = ef.default_params()
    with pytest.raises(AttributeError):
        p.tendon["FDS"].speed = 1.0  # type: ignore[misc]


def test_toml_and_json_round_trip(tmp_path):
    p = with_overrides(ef.default_params(), {"tendon.FDS.speed": 0.031, "passive.history_sign": "damping"})
    toml_file = tmp_path / "p.toml"
    toml_file.write_text(to_toml(p))
    assert load_params(toml_file) == p
    json_file = tmp_path / "p.json"
    json_file.write_text(json.dumps(to_dict(p)))
    assert load_params(json_file) == p
    assert from_dict(to_dict(p)) == p


def test_resolved_export_loads_back(tmp_path):
    from exufinger.model.routing import resolved_export

    p = ef.default_params()
    f = tmp_path / "export.json"
    f.write_text(json.dumps(resolved_export(p)))
    assert load_params(f) == p


def test_override_parsing_uses_toml_values():
    assert parse_overrides(["tendon.FDS.speed=0.03", "passive.enabled=false", "simulation.stop_joint=PIP"]) == {
        "tendon.FDS.speed": 0.03,
        "passive.enabled": False,
        "simulation.stop_joint": "PIP",
    }


@pytest.mark.parametrize(
    "key, value, fragment",
    [
        ("tendon.FDS.speed", -0.01, "tendon.FDS.speed = -0.01: out of range (allowed [0, 1] m/s)"),
        ("tendon.FDS.speed", math.nan, "tendon.FDS.speed = nan: not finite"),
        ("tendon.FDS.speed", "fast", "tendon.FDS.speed = 'fast': not a number"),
        ("segment.distal.mass", 0.0, "segment.distal.mass = 0.0: out of range (allowed (0, 1] kg)"),
        ("simulation.step", math.inf, "simulation.step = inf: not finite"),
        ("passive.static_argument", "both", "passive.static_argument = 'both': not one of relative, own"),
        ("tendon.FDP.moment_arm.DIP", 0.5, "tendon.FDP.moment_arm.DIP = 0.5: out of range (allowed [0.001, 0.03] m)"),
        ("routing.sheave_segment.PIP", "distal", "routing.sheave_segment.PIP = 'distal': not one of proximal, middle"),
        ("simulation.output_interval", 1.5e-4, "must be a whole multiple of simulation.step"),
    ],
)
def test_bad_values_name_field_value_and_range(key, value, fragment):
    with pytest.raises(ParameterError) as info:
        with_overrides(ef.default_params(), {key: value})
    assert fragment in str(info.value)


def test_unknown_keys_are_errors():
    with pytest.raises(ParameterError, match=r"tendon\.FDS\.sped: unknown key"):
        with_overrides(ef.default_params(), {"tendon.FDS.sped": 0.03})
    data = to_dict(ef.default_params())
    data["rope"]["colour"] = "red"
    with pytest.raises(ParameterError, match=r"rope\.colour: unknown key"):
        from_dict(data)


def test_malformed_file_is_a_parameter_error(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[segment\nlength = ")
    with pytest.raises(ParameterError, match="malformed TOML"):
        load_params(f)
    with pytest.raises(ParameterError, match="cannot read"):
        load_params(tmp_path / "missing.toml")


def test_files_written_before_later_keys_existed_still_load(tmp_path):
    """A parameter file (or an FMU's packed set) from before the step-control keys: those keys take the
    values that reproduce the model as it was (ADDED_LATER); any other missing key is still an error."""
    import dataclasses

    from exufinger.params import ADDED_LATER

    data = to_dict(ef.default_params())
    for key in ADDED_LATER:
        *tables, name = key.split(".")
        found = [data]
        for t in tables:  # '*': every tendon
            found = [f[k] for f in found for k in (f if t == "*" else [t])]
        for table in found:
            del table[name]
    old = tmp_path / "old.json"
    old.write_text(json.dumps(data))
    p = load_params(old)
    assert (
        p.simulation.step_control,
        p.simulation.step_tolerance,
        p.simulation.newton_tolerance,
        p.simulation.rope_model,
    ) == ("fixed", 1e-6, 1e-8, "reeving")
    assert p.joint_limits.enabled is False  # the model had no joint-range limits
    # the packaged defaults differ from the old model only in the limits and the numerics of the keys added later
    old_numerics = {k: v for k, v in ef.NUMERICS["reference"].items() if k in ADDED_LATER}
    expected = ef.with_overrides(ef.default_params(), old_numerics)
    assert dataclasses.replace(p, joint_limits=expected.joint_limits) == expected
    del data["simulation"]["spectral_radius"]
    old.write_text(json.dumps(data))
    with pytest.raises(ParameterError, match=r"simulation\.spectral_radius: missing"):
        load_params(old)
