"""`exufinger validate`: both presets against data the paper did not use (docs/validation/VALIDATION.md). The
checks report what the model gives; these tests pin the findings the docs state and the report's form."""

import json
import math
import subprocess
import sys

import pytest

import exufinger as ef
from exufinger.studies import validate


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("validation")
    checks = validate.validate(out)
    return out, checks


def _check(checks, preset, quantity):
    return next(c for c in checks if c.preset == preset and c.quantity == quantity)


def test_the_report_is_written_whole(report):
    out, checks = report
    assert sorted(p.name for p in out.iterdir()) == sorted(validate.OUTPUTS)
    record = json.loads((out / "validation.json").read_text())
    # per preset: 9 single-tendon shares (FDS, FDP, EDC), 9 excursions, the order, 3 stimulation rows
    assert len(record["checks"]) == len(checks) == 2 * (9 + 9 + 1 + 3)
    text = (out / "VALIDATION.md").read_text()
    for preset in ("paper", "physiological"):
        passed = sum(c.passed for c in checks if c.preset == preset)
        assert f"| {preset} | {passed} of 22 |" in text


def test_fds_alone_moves_the_dip_only_with_the_papers_reading(report):
    _, checks = report
    paper = _check(checks, "paper", "FDS share of DIP")
    physiological = _check(checks, "physiological", "FDS share of DIP")
    assert not paper.passed and paper.model > 20.0  # the literal reading of eq. (1) pushes the DIP
    assert physiological.passed and abs(physiological.model) <= 5.0


def test_the_moment_arm_order_holds_only_in_the_physiological_preset(report):
    _, checks = report
    assert not _check(checks, "paper", "PIP moment arm FDP > FDS").passed
    assert _check(checks, "physiological", "PIP moment arm FDP > FDS").passed


def test_the_extensor_is_checked_only_where_a_preset_has_one(report):
    _, checks = report
    paper = [c for c in checks if c.preset == "paper" and c.quantity.startswith("EDC")]
    assert len(paper) == 6 and all(c.model == "no such tendon" and not c.passed for c in paper)
    share = _check(checks, "physiological", "EDC share of MCP")
    assert share.passed and "extension" in share.note  # EDC alone extends the finger
    excursion = _check(checks, "physiological", "EDC excursion over MCP 0-90 deg")
    assert excursion.model < 0.0  # flexion lengthens the extensor


def test_constant_moment_arms_give_the_arm_times_90_degrees_of_excursion(report):
    _, checks = report
    p = ef.default_params("physiological")
    for tendon in ("FDS", "FDP", "EDC"):
        for joint in p.tendon[tendon].crossed():
            c = _check(checks, "physiological", f"{tendon} excursion over {joint} 0-90 deg")
            expected = 1e3 * p.tendon[tendon].sign() * p.tendon[tendon].moment_arm[joint] * math.pi / 2
            assert c.model == pytest.approx(expected, abs=0.006), (tendon, joint)


def test_shares_add_up_to_the_whole_flexion(report):
    out, _ = report
    record = json.loads((out / "validation.json").read_text())
    for preset in ("paper", "physiological"):
        for tendon in ("FDS", "FDP"):
            model = record["single_tendon"][preset][tendon]["model"]
            assert sum(model["share_pct"].values()) == pytest.approx(100.0)


def test_the_command_line_prints_one_line_per_check(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "exufinger", "validate", "--preset", "paper", "--out", str(tmp_path / "v")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 23 and "checks passed; report:" in lines[-1]


def test_the_committed_record_is_what_validate_gives(report):
    """docs/validation/validation.json (the source of the generated summary in docs/PARAMS.md) holds the checks a
    fresh `exufinger validate` gives: a change of the model that moves one fails here until it is regenerated."""
    from pathlib import Path

    out, _ = report
    fresh = json.loads((out / "validation.json").read_text())
    committed = json.loads(
        (Path(__file__).resolve().parents[1] / "docs/validation/validation.json").read_text(encoding="utf-8")
    )
    fresh.pop("elapsed_s"), committed.pop("elapsed_s")
    assert fresh.keys() == committed.keys()
    # the unrounded shares to 1e-9 (relative): the same model on another CPU may differ in the last bits
    assert _close(fresh, committed), "regenerate: exufinger validate --out docs/validation"


def _close(a, b) -> bool:
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return isinstance(b, list) and len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, (int, float)):
        return math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    return a == b


def test_the_fds_pip_excursion_is_as_far_above_myohand_as_the_page_says(report):
    """docs/PARAMS.md: 'both give FDS a PIP excursion 36 % above MyoHand's'."""
    from helpers import assert_documented

    _, checks = report
    above = {
        p: round(100 * (c.model / c.published - 1))
        for p in ("paper", "physiological")
        for c in [_check(checks, p, "FDS excursion over PIP 0-90 deg")]
    }
    assert len(set(above.values())) == 1, above
    assert_documented("PARAMS.md", f"both give FDS a PIP excursion {above['paper']} % above MyoHand's")
