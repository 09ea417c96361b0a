"""The paper's headline results on the packaged defaults (tolerances are the paper-comparison
tolerances of data/targets.toml)."""

import json
import math

import pytest

from exufinger.params import default_params
from exufinger.simulation import scenarios
from exufinger.studies.calibrate import stop_state
from exufinger.studies.reproduce import build_rows, mean_rate_deg_s, onset_times
from exufinger.studies.targets import LITERATURE, PAPER_FIG6, PAPER_SENSITIVITY, bounds


@pytest.fixture(scope="module")
def all_results(run_cache):
    return {name: run_cache(name) for name in scenarios.names("reproduction")}


@pytest.fixture(scope="module")
def rows(all_results):
    return build_rows(all_results)


@pytest.mark.parametrize("joint", ["DIP", "PIP", "MCP"])
def test_fig6_net_changes_within_5_deg(all_results, joint):
    st = stop_state(all_results["fig6-passive"])
    assert abs(st.change_deg[joint] - PAPER_FIG6[joint]) <= 5.0, st.change_deg


def test_fig6_stop_time_within_50_ms(all_results):
    assert abs(stop_state(all_results["fig6-passive"]).t - 0.63) <= 0.05


def test_fig6_dip_and_pip_faster_than_mcp_and_start_together(all_results):
    r = all_results["fig6-passive"]
    rate = {j: mean_rate_deg_s(r, j) for j in ("MCP", "PIP", "DIP")}
    assert rate["DIP"] > rate["MCP"] and rate["PIP"] > rate["MCP"], rate
    on = onset_times(r)
    assert all(v is not None for v in on.values()), on
    assert max(on.values()) - min(on.values()) <= 0.05, on


@pytest.mark.parametrize("name", list(PAPER_SENSITIVITY))
def test_sensitivity_sign_and_magnitude(rows, name):
    row = next(r for r in rows if r.scenario == name)
    paper = PAPER_SENSITIVITY[name]
    assert abs(row.model - paper) <= 5.0, (name, row.model, paper)
    if paper != 0.0:
        assert math.copysign(1, row.model) == math.copysign(1, paper)


def test_rows_cover_every_reported_quantity_and_serialise(rows):
    scen = {r.scenario for r in rows}
    assert {"fig5-no-passive", "fig6-passive", "fig7-no-proximal-pulleys", "no-pulleys", "no-pulleys-1x"} <= scen
    assert set(PAPER_SENSITIVITY) <= scen
    for r in rows:
        d = r.to_json()
        assert set(d) >= {"scenario", "quantity", "paper", "model", "unit", "tolerance", "pass", "fitted"}
        json.dumps(d)
        assert d["pass"] in (True, False)


def test_packaged_moment_arms_inside_literature_ranges():
    for preset in ("paper", "physiological"):
        p = default_params(preset)
        for tendon, joint in LITERATURE:
            if tendon in p.tendon:  # (the paper preset has no extensor)
                lo, hi = bounds(tendon, joint)
                assert lo <= p.tendon[tendon].moment_arm[joint] <= hi, (preset, tendon, joint)


def test_the_committed_record_is_what_the_model_gives(run_cache):
    """docs/reproduction/reproduction.json, which the docs' generated blocks are made from, holds the rows, the
    ambiguity study and the stimulation measures that the current model gives (as `exufinger reproduce` rounds
    them): a change of the model that moves one fails here until the record is regenerated."""
    from pathlib import Path

    import exufinger as ef
    from exufinger.studies.reproduce import PAPER_GROUPS, ambiguity_jobs, ambiguity_rows, stimulation_measures

    record = json.loads((Path(__file__).resolve().parents[1] / "docs/reproduction/reproduction.json").read_text())
    res = {n: run_cache(n) for group in PAPER_GROUPS for n in scenarios.names(group)}
    rows = [r.to_json() for r in build_rows(res)]
    assert rows == record["rows"], "regenerate: exufinger reproduce --out docs/reproduction"
    amb = ambiguity_rows([ef.simulate(name, overrides=ov) for name, ov in ambiguity_jobs()])
    assert amb == record["ambiguity"]
    stim = {n: stimulation_measures(res[n]) for n in scenarios.names("stimulation")}
    for name, measures in record["stimulation"].items():
        for key, value in measures.items():
            assert stim[name][key] == pytest.approx(value, rel=1e-9, abs=1e-12), (name, key)


@pytest.mark.parametrize(
    "folder, module",
    [("docs/reproduction", "exufinger.studies.reproduce"), ("docs/validation", "exufinger.studies.validate")],
)
def test_the_committed_result_folders_are_ones_their_command_may_replace(folder, module):
    """`exufinger reproduce --out docs/reproduction` and `exufinger validate --out docs/validation` (the
    documented way to regenerate them) replace their folder as a whole and refuse one holding other files: the
    committed folders hold only what the command writes."""
    import importlib
    from pathlib import Path

    from exufinger.simulation.files import foreign_entries

    mod = importlib.import_module(module)
    patterns = getattr(mod, "OUTPUT_PATTERNS", None) or mod.OUTPUTS
    assert foreign_entries(Path(__file__).resolve().parents[1] / folder, patterns) == []
