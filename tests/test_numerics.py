"""The fast numerics (the packaged default, exufinger.params.NUMERICS) against the reference ones: every row of
the reproduction within 0.01 deg (0.01 percentage points for the sensitivity rows) and 1 ms, and every run's
interpolated stop within the same bounds. The model is the same; only the numerical methods differ."""

import pytest

import exufinger as ef
from exufinger.params import NUMERICS
from exufinger.simulation import scenarios
from exufinger.studies.reproduce import build_rows, fig8_rows

ANGLE_DEG = 0.01
TIME_S = 1e-3
REPRODUCTION = scenarios.names("reproduction")


def test_the_packaged_presets_have_the_fast_numerics():
    for preset in ef.params.PRESETS:
        assert ef.with_numerics(ef.default_params(preset), "fast") == ef.default_params(preset), preset
    assert set(NUMERICS["fast"]) == set(NUMERICS["reference"])


def test_an_unknown_numerics_name_is_refused_naming_the_known_ones():
    with pytest.raises(ef.ParameterError, match="numerics = 'quick': unknown .known: fast, reference"):
        ef.simulate("fig6-passive", numerics="quick")


def test_overrides_win_over_the_numerics():
    p = ef.scenario_params(
        "fig6-passive", ef.with_numerics(ef.default_params(), "reference"), {"simulation.step_control": "adaptive"}
    )
    assert p.simulation.step_control == "adaptive" and p.simulation.user_functions == "python"


def test_auto_ropes_are_moment_arm_ropes_wherever_the_routing_allows_them(run_cache):
    from exufinger.model.ropes import moment_arm_tendons

    for name in REPRODUCTION:
        p = run_cache(name).params
        removed = not all(p.routing.pulleys.values())
        assert moment_arm_tendons(p) == (() if removed else p.tendons), name


def _within(fast, ref, unit):
    if isinstance(ref, (bool, str)) or isinstance(fast, (bool, str)):
        return fast == ref
    return abs(fast - ref) <= (TIME_S if unit == "s" else ANGLE_DEG)


def test_every_length_drive_row_is_within_the_bounds_of_the_reference(run_cache, reference_cache):
    fast = build_rows({n: run_cache(n) for n in REPRODUCTION})
    ref = build_rows({n: reference_cache(n) for n in REPRODUCTION})
    assert [r.quantity for r in fast] == [r.quantity for r in ref]
    off = [
        (f.scenario, f.quantity, f.model, r.model) for f, r in zip(fast, ref) if not _within(f.model, r.model, r.unit)
    ]
    assert not off, off
    assert [r.passed for r in fast] == [r.passed for r in ref]


@pytest.mark.parametrize("name", REPRODUCTION)
def test_the_interpolated_stop_is_within_the_bounds_of_the_reference(name, run_cache, reference_cache):
    (t_fast, c_fast), (t_ref, c_ref) = run_cache(name).stop_crossing(), reference_cache(name).stop_crossing()
    assert abs(t_fast - t_ref) <= TIME_S
    assert max(abs(c_fast[j] - c_ref[j]) for j in ef.JOINTS) <= ANGLE_DEG, (c_fast, c_ref)
    assert run_cache(name).stop_reason == reference_cache(name).stop_reason


@pytest.mark.slow
def test_the_stimulation_rows_are_within_the_bounds_of_the_reference(run_cache, reference_cache):
    """Fig. 8 under the reference numerics: 7 s of Python user functions at 0.1 ms steps (about a minute)."""
    fast, ref = fig8_rows(run_cache("fig8-stimulation")), fig8_rows(reference_cache("fig8-stimulation"))
    off = [(f.quantity, f.model, r.model) for f, r in zip(fast, ref) if not _within(f.model, r.model, r.unit)]
    assert not off, off
    for name in scenarios.names("stimulation"):
        f, r = run_cache(name), reference_cache(name)
        for j in ef.JOINTS:
            assert abs(f.angles_deg(-1)[j] - r.angles_deg(-1)[j]) <= ANGLE_DEG, (name, j)


def test_the_command_line_switches_the_numerics(capsys):
    """`--numerics reference` gives the reference numerics and `--set` still wins; an unknown name is a usage
    error naming the known ones (exit 2, no traceback)."""
    import json

    from exufinger.cli.app import main

    assert main(["params", "fig6-passive", "--json", "--numerics", "reference"]) == 0
    sim = json.loads(capsys.readouterr().out)["params"]["simulation"]
    assert {
        f"simulation.{k}": sim[k] for k in ("user_functions", "step_control", "newton_tolerance", "rope_model", "chain")
    } == (NUMERICS["reference"])
    assert (
        main(
            ["params", "fig6-passive", "--json", "--numerics", "reference", "--set", "simulation.step_control=adaptive"]
        )
        == 0
    )
    assert json.loads(capsys.readouterr().out)["params"]["simulation"]["step_control"] == "adaptive"
    with pytest.raises(SystemExit) as info:
        main(["run", "fig6-passive", "--numerics", "quick"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and "fast" in err and "reference" in err and "Traceback" not in err
