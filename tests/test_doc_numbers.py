"""Numbers typed in docs/REPRODUCTION.md that are not generated blocks: each is recomputed with the command the
page names and compared with the text as written, so that a change of the model that moves one fails here
instead of leaving the page stale."""

import re
from pathlib import Path

import pytest

import exufinger as ef
from exufinger.model.geometry import comparison

REPRODUCTION = (Path(__file__).resolve().parents[1] / "docs" / "REPRODUCTION.md").read_text(encoding="utf-8")


def _final(overrides, scenario="fig6-passive"):
    """`exufinger run SCENARIO --set ...`: the net changes [deg] at the last sample, rounded as the page and
    `run` show them."""
    r = ef.simulate(scenario, overrides=overrides)
    return [f"{r.change_deg()[j]:.2f}" for j in ef.JOINTS]


def test_the_stiffness_evidence_is_what_the_commands_give():
    """'multiplying EA by 10 changes the Fig. 6 result by less than 0.2 deg (... MCP 43.50, PIP 73.11, DIP 63.10
    vs 43.49, 73.11, 63.08 deg; EA / 10: 43.46, 73.05, 62.85 deg)'."""
    default = _final({})
    stiff = _final({"rope.axial_stiffness": 2e6})
    soft = _final({"rope.axial_stiffness": 2e4})
    text = (
        f"MCP {stiff[0]}, PIP {stiff[1]}, DIP {stiff[2]} vs {default[0]}, {default[1]}, {default[2]} deg; "
        f"EA / 10: {soft[0]}, {soft[1]}, {soft[2]} deg"
    )
    assert text in " ".join(REPRODUCTION.split()), text


@pytest.mark.parametrize("damping, stiffness", [(60, 2e5), (60, 2e6), (600, 2e5), (600, 2e6), (6000, 2e6)])
def test_the_damping_table_is_what_the_commands_give(damping, stiffness):
    """The Fig. 5 rows of the rope-damping table (`exufinger run fig5-no-passive --json --set
    rope.axial_damping=DA --set rope.axial_stiffness=EA`): stop time and the three net changes."""
    r = ef.simulate("fig5-no-passive", overrides={"rope.axial_damping": damping, "rope.axial_stiffness": stiffness})
    ch = r.change_deg()
    ea = f"{stiffness:.0e}".replace("e+0", "e")
    da = "**600 (default)**" if damping == 600 and stiffness == 2e5 else str(damping)
    row = f"| {da} | {ea} | {r.t_stop:.3f} | {ch['MCP']:.1f} / {ch['PIP']:.1f} / {ch['DIP']:.1f} |"
    assert row in REPRODUCTION, row


def test_the_geometric_mass_check_is_what_the_function_gives():
    """'gives masses 19.57 / 6.45 / 3.78 g ..., inertias 44.8 / 6.1 / 2.24 g cm^2 ... and centres of mass 24.1 /
    14.5 / 12.0 mm' (exufinger.model.geometry.comparison)."""
    rows = comparison(ef.default_params())
    text = " ".join(REPRODUCTION.split())
    masses = " / ".join(f"{r['mass_geometry_g']:.2f}" for r in rows)
    inertias = " / ".join(f"{r['inertia_geometry_gcm2']:.3g}" for r in rows)
    coms = " / ".join(f"{r['com_geometry_mm']:.1f}" for r in rows)
    assert f"masses {masses} g" in text and f"inertias {inertias} g cm^2" in text, (masses, inertias)
    assert re.search(rf"centres of mass {re.escape(coms)} mm", text), coms
