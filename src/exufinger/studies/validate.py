"""``exufinger validate``: both parameter presets against data the paper did not use.

Data sets (``data/validation.toml``, with their citations):

- **single-tendon loading** (Nimbarte et al. 2008, cadaver): how one tendon's pull is shared among MCP, PIP
  and DIP. Each tendon alone is pulled with a slow force ramp from the relaxed posture (the posture where the
  passive torques vanish); at the instant its total flexion equals the study's, each joint's share of it is
  compared with the study's share;
- **tendon excursion** over 0-90 deg of each joint alone (the MyoHand model; An et al. 1983's regressions were
  not available): the model's path-length change, no simulation;
- **moment-arm order**: FDP's PIP moment arm above FDS's, as every anatomical source has it;
- **electrical stimulation** (the paper's own Fig. 8, qualitatively): the rows of the reproduction report for
  ``fig8-stimulation``, per preset.

Passive torque-angle data behind Table 2 are not published, so that check of the issue cannot be made. The
results are written by :func:`validate` as VALIDATION.md, validation.json and validation.png.
"""

from __future__ import annotations

import json
import time
import tomllib
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from exufinger.params import JOINTS, PRESETS, Params, default_params, with_overrides
from exufinger.simulation.files import ResultFolder, save_figure, write_atomic
from exufinger.simulation.result import Result
from exufinger.studies.reproduce import cell

DATA: dict[str, Any] = tomllib.loads(resources.files("exufinger.data").joinpath("validation.toml").read_text("utf-8"))
"""The packaged validation data (data/validation.toml)."""
OUTPUTS = ("VALIDATION.md", "validation.json", "validation.png")
"""What :func:`validate` writes into its folder (the folder is replaced as a whole)."""


@dataclass
class Check:
    preset: str
    data_set: str
    quantity: str
    published: Any
    model: Any
    unit: str
    tolerance: str
    passed: bool
    note: str = ""


def single_tendon_run(params: Params, tendon: str) -> Result:
    """``tendon`` alone pulled with the force ramp of the data file, the other rope slack, from the relaxed
    posture, with the FMU's numerics."""
    from exufinger.simulation.runner import run_params
    from exufinger.simulation.scenarios import relaxed_run

    ramp = DATA["single_tendon"]["ramp_N"]
    tables = {tn: ramp if tn == tendon else [[0.0, 0.0]] for tn in params.tendons}
    overrides = relaxed_run(params, "force", tables, ramp[-1][0])
    return run_params(with_overrides(params, overrides), f"single-tendon-{tendon}")


def single_tendon_data() -> dict[str, dict[str, float]]:
    """The single-tendon data sets by tendon: each joint's published rotation [deg] (flexion for a flexor,
    extension for an extensor)."""
    return _tables(DATA["single_tendon"])


def shares_at_total(r: Result, total_deg: float, sign: float = 1.0) -> tuple[dict[str, float], float] | None:
    """Each joint's share [%] of the rotation at the first sample where the total rotation (the sum of the
    three changes from the start; flexion, or extension with ``sign`` -1) reaches ``total_deg``, and the time
    [s] of that sample; None if never."""
    change = np.column_stack([sign * (r[f"theta_{j}_deg"] - r[f"theta_{j}_deg"][0]) for j in JOINTS])
    total = change.sum(axis=1)
    reached = np.nonzero(total >= total_deg)[0]
    if len(reached) == 0:
        return None
    k = int(reached[0])
    return {j: float(100.0 * change[k, i] / total[k]) for i, j in enumerate(JOINTS)}, float(r.time[k])


def single_tendon_checks(preset: str, params: Params) -> tuple[list[Check], dict[str, Any]]:
    data = DATA["single_tendon"]
    tol, still = data["share_tolerance_pp"], data["no_motion_pp"]
    checks: list[Check] = []
    record: dict[str, Any] = {}
    for tn, published in single_tendon_data().items():
        total = sum(published.values())
        share_pub = {j: 100.0 * published[j] / total for j in JOINTS}
        record[tn] = {"published_share_pct": share_pub, "total_deg": total, "model": None}
        if tn not in params.tendon:
            checks += [Check(preset, "single tendon", f"{tn} share of {j}", round(share_pub[j], 1), "no such tendon",
                             "%", f"{tol:g} points", False, f"the {preset} preset has no {tn} tendon")
                       for j in JOINTS]  # fmt: skip
            continue
        sign = params.tendon[tn].sign()
        motion = "flexion" if sign > 0 else "extension"
        found = shares_at_total(single_tendon_run(params, tn), total, sign)
        for j in JOINTS:
            if found is None:
                checks.append(Check(preset, "single tendon", f"{tn} share of {j}", round(share_pub[j], 1),
                                    "not reached", "%", f"{tol:g} points", False,
                                    f"the ramp did not reach {total:.1f} deg of total {motion}"))  # fmt: skip
                continue
            shares, t = found
            share = shares[j]
            if published[j] == 0.0:
                ok, tolerance = abs(share) <= still, f"at most {still:g} points (no motion)"
            else:
                ok, tolerance = abs(share - share_pub[j]) <= tol, f"{tol:g} points"
            checks.append(
                Check(preset, "single tendon", f"{tn} share of {j}", round(share_pub[j], 1), round(share, 1) + 0.0, "%",
                      tolerance, bool(ok), f"at {total:.1f} deg total {motion}, reached at t = {t:.3f} s")
            )  # fmt: skip
        if found is not None:
            record[tn]["model"] = {"share_pct": found[0], "t_s": found[1]}
    return checks, record


def excursion_checks(preset: str, params: Params) -> list[Check]:
    """Each tendon's excursion [mm] for 0 -> 90 deg of one joint alone (the others at 0) against the data
    set's, shortening positive: the path length at 0 deg minus at 90 deg, from the model's own ropes."""
    from exufinger.studies.moment_arms import PathLengths

    data = DATA["excursion"]
    tol, still = data["tolerance_pct"], data["no_excursion_mm"]
    lengths = PathLengths(params) if any(t in params.tendon for t in _tables(data)) else None
    checks = []
    for tn, published in _tables(data).items():
        for k, j in enumerate(JOINTS):
            quantity, value = f"{tn} excursion over {j} 0-90 deg", published[j]
            if lengths is None or tn not in params.tendon:
                checks.append(Check(preset, "tendon excursion", quantity, value, "no such tendon", "mm",
                                    f"{tol:g} %", False, f"the {preset} preset has no {tn} tendon"))  # fmt: skip
                continue
            flexed = np.zeros(3)
            flexed[k] = np.pi / 2
            model = 1e3 * (lengths.length(tn, np.zeros(3)) - lengths.length(tn, flexed))
            if value == 0.0:
                ok, tolerance = abs(model) <= still, f"at most {still:g} mm"
            else:
                ok, tolerance = abs(model - value) <= tol / 100 * abs(value), f"{tol:g} %"
            checks.append(Check(preset, "tendon excursion", quantity, value, round(model, 2) + 0.0, "mm", tolerance,
                                bool(ok), "constant moment arms: the arm times 90 deg"))  # fmt: skip
    return checks


def _tables(data: dict[str, Any]) -> dict[str, dict[str, float]]:
    """The per-tendon tables of a data set (keys MCP, PIP, DIP)."""
    return {k: v for k, v in data.items() if isinstance(v, dict) and set(v) == set(JOINTS)}


def order_check(preset: str, params: Params) -> Check:
    fdp, fds = params.tendon["FDP"].moment_arm["PIP"], params.tendon["FDS"].moment_arm["PIP"]
    return Check(preset, "moment-arm order", "PIP moment arm FDP > FDS", True, bool(fdp > fds), "bool", "exact",
                 bool(fdp > fds), f"FDP {1e3 * fdp:.2f} mm, FDS {1e3 * fds:.2f} mm")  # fmt: skip


def stimulation_checks(preset: str, params: Params) -> list[Check]:
    from exufinger.simulation.runner import simulate
    from exufinger.studies.reproduce import fig8_rows

    rows = fig8_rows(simulate("fig8-stimulation", params=params))
    return [Check(preset, "stimulation (Fig. 8)", r.quantity, r.paper, r.model, r.unit, str(r.tolerance), r.passed,
                  r.note) for r in rows]  # fmt: skip


def validate(out: str | Path = "validation", presets: tuple[str, ...] = tuple(PRESETS)) -> list[Check]:
    """Check every preset of ``presets`` against the validation data and write VALIDATION.md,
    validation.json and validation.png to ``out``, replacing it as a whole."""
    t0 = time.perf_counter()
    output = ResultFolder(out, OUTPUTS, "validate")
    output.check()
    checks: list[Check] = []
    records: dict[str, Any] = {}
    for preset in presets:
        params = default_params(preset)
        single, records[preset] = single_tendon_checks(preset, params)
        checks += single + excursion_checks(preset, params) + [order_check(preset, params)]
        checks += stimulation_checks(preset, params)
    with output as folder:
        figure = _figure(records, folder / "validation.png")
        elapsed = round(time.perf_counter() - t0, 1)
        write_atomic(folder / "VALIDATION.md", _markdown(checks, presets, elapsed, figure))
        record = {"checks": [asdict(c) for c in checks], "single_tendon": records, "elapsed_s": elapsed}
        write_atomic(folder / "validation.json", json.dumps(record, indent=2) + "\n")
    return checks


def _figure(records: dict[str, Any], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tendons = list(single_tendon_data())
    fig, axes = plt.subplots(1, len(tendons), figsize=(5 * len(tendons), 4), sharey=True, squeeze=False)
    axes = axes[0]
    width = 0.8 / (1 + len(records))
    x = np.arange(len(JOINTS))
    for ax, tn in zip(axes, tendons):
        first = next(iter(records.values()))[tn]
        ax.bar(x, [first["published_share_pct"][j] for j in JOINTS], width, color="0.6", label="Nimbarte 2008")
        for k, (preset, rec) in enumerate(records.items(), 1):
            model = rec[tn]["model"]
            if model is not None:
                ax.bar(x + k * width, [model["share_pct"][j] for j in JOINTS], width, label=f"exufinger {preset}")
        ax.set_xticks(x + 0.5 * width * len(records), JOINTS)
        ax.set_title(f"{tn} alone: share of the rotation")
        ax.axhline(0.0, color="k", lw=0.8)
    axes[0].set_ylabel("share of the total rotation [%]")
    axes[0].legend(fontsize=8)
    fig.tight_layout()
    saved = save_figure(fig, path)
    plt.close(fig)
    return saved


def _markdown(checks: list[Check], presets: tuple[str, ...], elapsed: float, figure: Path) -> str:
    lines = [
        "# exufinger validation: both presets against data the paper did not use",
        "",
        f"Generated by `exufinger validate` in {elapsed:.1f} s. Data and tolerances: "
        "src/exufinger/data/validation.toml (with citations); method: exufinger.studies.validate.",
        "",
        "| preset | passed |",
        "|---|---|",
    ]
    for preset in presets:
        mine = [c for c in checks if c.preset == preset]
        lines.append(f"| {preset} | {sum(c.passed for c in mine)} of {len(mine)} |")
    lines += [
        "",
        "| preset | data set | quantity | published | model | unit | tolerance | pass | note |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for c in checks:
        lines.append(
            f"| {c.preset} | {c.data_set} | {c.quantity} | {cell(c.published)} | {cell(c.model)} | {c.unit} | "
            f"{c.tolerance} | {'PASS' if c.passed else '**FAIL**'} | {c.note} |"
        )
    lines += [
        "",
        "Single-tendon loading: " + DATA["single_tendon"]["source"] + ". Tendon excursion: "
        + DATA["excursion"]["source"] + ". Moment-arm order: "
        + DATA["moment_arm_order"]["source"] + ". Stimulation: the paper's Fig. 8 (qualitative findings of its "
        "text). The passive torque-angle data behind Table 2 are not published, so they cannot be checked.",
        "",
        f"![single-tendon shares]({figure.name})",
        "",
    ]  # fmt: skip
    return "\n".join(lines)
