"""``exufinger reproduce``: every experiment of Kamper et al. (2002), our numbers beside the paper's.

:func:`reproduce` runs the scenario registry, builds one :class:`Row` per quantity the paper reports and
writes ``REPORT.md``, ``reproduction.json`` and the figures. Which numbers were fitted by
``exufinger calibrate`` and which are predictions is part of every row.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import sys
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from exufinger.params import JOINTS, ParameterError, Params, default_params
from exufinger.simulation import interrupts, scenarios
from exufinger.simulation.files import ResultFolder, figure_png, write_atomic, write_bytes_atomic
from exufinger.simulation.result import Result
from exufinger.studies.calibrate import DEFAULT_FIT, literature_summary, stop_state
from exufinger.studies.targets import (
    EXTENSION_MAX_DEG,
    LITERATURE,
    NO_PULLEYS_RANGE,
    PAPER_FIG5,
    PAPER_FIG6,
    PAPER_FIG7_T_STOP,
    PAPER_NO_PULLEYS_MCP,
    PAPER_SENSITIVITY,
    SENSITIVITY_TOLERANCE,
    TOLERANCE,
    bounds,
)


@dataclass
class Row:
    scenario: str
    quantity: str
    paper: Any
    model: Any
    unit: str
    tolerance: Any
    passed: bool
    basis: str
    """'fitted' (calibrated on it), 'predicted', or 'stop rule' (fixed by the stop angle)."""
    note: str = ""

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        d["pass"] = d.pop("passed")
        d["fitted"] = self.basis == "fitted"
        return d


def _fitted(scenario: str) -> str:
    return "fitted" if scenario in DEFAULT_FIT else "predicted"


def _num_row(scenario, quantity, paper, model, unit, tol, basis, note="") -> Row:
    return Row(
        scenario, quantity, paper, round(float(model), 3), unit, tol, bool(abs(model - paper) <= tol), basis, note
    )


def mean_rate_deg_s(r: Result, joint: str) -> float:
    """Net change over the run divided by its duration [deg/s]."""
    return r.change_deg()[joint] / r.t_stop


def onset_times(r: Result, until: float | None = None) -> dict[str, float | None]:
    """Start of sustained flexion [s] of each joint: the first sample from which its angular velocity stays
    positive to the end of the run, or to time ``until`` [s] (None if it never does)."""
    n = len(r.time) if until is None else int(np.searchsorted(r.time, until, side="right"))
    out: dict[str, float | None] = {}
    for j in JOINTS:
        not_flexing = np.nonzero(r[f"omega_{j}"][:n] <= 0.0)[0]
        if len(not_flexing) == 0:
            out[j] = float(r.time[0])
        elif not_flexing[-1] + 1 < n:
            out[j] = float(r.time[not_flexing[-1] + 1])
        else:
            out[j] = None
    return out


def stimulation_measures(r: Result) -> dict[str, Any]:
    """What the paper reports of its stimulation experiment (Fig. 8), measured on a stimulation run while the
    current rises and is held (up to the end of the hold): the flexion onsets (as :func:`onset_times`: from
    when each joint's velocity stays positive) and their spread [s], each joint's peak flexion rate [deg/s] and
    largest flexion from the start [deg]."""
    onsets = onset_times(r, until=scenarios.FIG8_CURRENT_MA[2][0] + 1e-12)  # to the end of the hold
    known = [v for v in onsets.values() if v is not None]
    return {
        "onsets_s": onsets,
        "onset_spread_s": max(known) - min(known) if len(known) == len(JOINTS) else math.inf,
        "peak_rate_deg_s": {j: float(np.degrees(r[f"omega_{j}"].max())) for j in JOINTS},
        "flexion_deg": {j: float(r[f"theta_{j}_deg"].max() - r.angles_deg(0)[j]) for j in JOINTS},
    }


def largest_extension_deg(r: Result, joint: str) -> float:
    """Largest excursion [deg] of ``joint`` below its initial angle during the run (0 if none)."""
    return float(max(0.0, r.angles_deg(0)[joint] - np.min(r[f"theta_{joint}_deg"])))


def _run(args: tuple[str, Params | None, dict[str, Any] | None]) -> Result:
    from exufinger.simulation.runner import simulate

    name, params, overrides = args
    r = simulate(name, params=params, overrides=overrides)
    r.meta.pop("model", None)  # Exudyn objects do not cross process boundaries
    return r


def _checked_time_limit(name: str, params: Params | None, overrides: dict[str, Any] | None) -> float:
    """The simulated time limit [s] of a job (how long it may run: :func:`run_all` starts the longest first);
    raises ParameterError if the job cannot start, so that no job runs before every one is known to be
    runnable."""
    from exufinger.simulation.runner import scenario_params, start_problems

    p = scenario_params(name, params, overrides)
    problems = start_problems(p)
    if problems:
        raise ParameterError(problems)
    return p.simulation.t_end


def job_label(name: str, overrides: dict[str, Any] | None) -> str:
    """How a job shows in the progress lines: the scenario and, if any, its extra overrides."""
    if not overrides:
        return name
    return f"{name} [" + ", ".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in overrides.items()) + "]"


def run_all(
    params: Params | None,
    jobs: list[tuple[str, dict[str, Any] | None]],
    workers: int,
    label: str = "reproduce",
    on_result: Callable[[int, Result], None] | None = None,
) -> list[Result]:
    """Run ``(scenario, overrides)`` jobs, ``workers`` processes at a time, with a progress line each; every job
    is checked before any runs (ParameterError). ``on_result(index, result)`` is called in this process as
    each job ends, in the order they end (e.g. to draw a figure while the other jobs run); the results are
    returned in the jobs' order."""
    t0 = time.perf_counter()
    tasks = [(name, params, ov) for name, ov in jobs]
    limits = [_checked_time_limit(*task) for task in tasks]
    by_index: dict[int, Result] = {}

    def done(k: int, i: int, r: Result) -> None:
        _progress(label, k, len(tasks), r, job_label(*jobs[i]), t0)
        by_index[i] = r
        if on_result is not None:
            on_result(i, r)

    workers = min(workers, len(tasks))  # no more processes than runs
    if workers > 1:
        # the longest runs first, so that no worker is left with one at the end
        order = sorted(range(len(tasks)), key=lambda i: -limits[i])
        # leaving the with block for any reason (an error, SIGINT, SIGTERM) terminates the workers
        with multiprocessing.Pool(workers, initializer=interrupts.worker_init) as pool:
            for k, (i, r) in enumerate(pool.imap_unordered(_indexed_run, [(i, tasks[i]) for i in order]), 1):
                done(k, i, r)
    else:
        for k, task in enumerate(tasks, 1):
            done(k, k - 1, _run(task))
    return [by_index[i] for i in range(len(tasks))]


def _indexed_run(args: tuple[int, tuple[str, Params | None, dict[str, Any] | None]]) -> tuple[int, Result]:
    return args[0], _run(args[1])


def _progress(label: str, k: int, n: int, r: Result, job: str, t0: float) -> None:
    if r.stop_reason == "stop_angle":
        what, ch = "", r.change_deg()
    else:  # a run to its time limit (the stimulation protocol returns to rest): its largest flexion
        what = "peak "
        ch = {j: float(np.max(r[f"theta_{j}_deg"]) - r[f"theta_{j}_deg"][0]) for j in JOINTS}
    print(
        f"{label}: [{k:2d}/{n}] {job:<26s} t_stop {r.t_stop:.3f} s  {what}"
        + " ".join(f"{j} {round(ch[j], 1) + 0.0:+6.1f}" for j in JOINTS)
        + f"  ({time.perf_counter() - t0:5.1f} s)",
        file=sys.stderr,
        flush=True,
    )


def build_rows(res: dict[str, Result]) -> list[Row]:
    """Every row of the reproduction: the paper's number beside the model's, by experiment."""
    rows = _fig6_rows(res) + _fig5_rows(res) + _fig7_rows(res) + _pulley_rows(res) + _sensitivity_rows(res)
    return rows + (fig8_rows(res["fig8-stimulation"]) if "fig8-stimulation" in res else [])


def fig8_rows(r: Result) -> list[Row]:
    """Fig. 8 (electrical stimulation of FDS and FDP, through the muscle model): the paper's qualitative
    findings, each a predicted row (nothing of the muscle model was fitted to them)."""
    m = stimulation_measures(r)
    tol_t = TOLERANCE["time"]
    rate, flex = m["peak_rate_deg_s"], m["flexion_deg"]
    faster = bool(rate["DIP"] > rate["MCP"] and rate["PIP"] > rate["MCP"])
    most = max(flex, key=flex.get)
    name = "fig8-stimulation"
    return [
        Row(
            name,
            "spread of the flexion onsets (sustained positive velocity, up to the end of the hold)",
            0.0,
            round(m["onset_spread_s"], 4),
            "s",
            tol_t,
            bool(m["onset_spread_s"] <= tol_t),
            "predicted",
            "onsets [s]: "
            + ", ".join(f"{j} {v:.3f}" if v is not None else f"{j} never" for j, v in m["onsets_s"].items()),
        ),
        Row(
            name,
            "peak rate DIP > MCP and PIP > MCP",
            True,
            faster,
            "bool",
            "exact",
            faster,
            "predicted",
            "peak rates [deg/s]: " + ", ".join(f"{j} {v:.1f}" for j, v in rate.items()),
        ),
        Row(
            name,
            "joint with the largest flexion",
            "PIP",
            most,
            "joint",
            "exact",
            most == "PIP",
            "predicted",
            "largest flexion from the start [deg]: "
            + ", ".join(f"{j} {v:.1f}" for j, v in flex.items())
            + "; largest angle [deg]: "
            + ", ".join(f"{j} {float(r[f'theta_{j}_deg'].max()):.1f}" for j in JOINTS),
        ),
    ]


def _fig6_rows(res: dict[str, Result]) -> list[Row]:
    f6 = res["fig6-passive"]
    s6 = stop_state(f6)
    tol_a, tol_t = TOLERANCE["angle"], TOLERANCE["time"]
    rows: list[Row] = []
    for j in ("DIP", "PIP", "MCP"):
        basis = "stop rule" if j == "PIP" else _fitted("fig6-passive")
        rows.append(_num_row("fig6-passive", f"net change {j}", PAPER_FIG6[j], s6.change_deg[j], "deg", tol_a, basis))
    rows.append(_num_row("fig6-passive", "time at stop", PAPER_FIG6["t"], s6.t, "s", tol_t, _fitted("fig6-passive")))
    rates = {j: mean_rate_deg_s(f6, j) for j in JOINTS}
    rows.append(
        Row(
            "fig6-passive",
            "mean rate DIP > MCP and PIP > MCP",
            True,
            bool(rates["DIP"] > rates["MCP"] and rates["PIP"] > rates["MCP"]),
            "bool",
            "exact",
            bool(rates["DIP"] > rates["MCP"] and rates["PIP"] > rates["MCP"]),
            "predicted",
            "rates [deg/s]: " + ", ".join(f"{j} {v:.0f}" for j, v in rates.items()),
        )
    )
    on = onset_times(f6)
    onsets = [v for v in on.values() if v is not None]
    spread = max(onsets) - min(onsets) if len(onsets) == len(on) else math.inf
    rows.append(
        Row(
            "fig6-passive",
            "spread of the flexion onsets (sustained positive velocity)",
            0.0,
            round(spread, 4),
            "s",
            tol_t,
            bool(spread <= tol_t),
            "predicted",
            "onsets [s]: "
            + ", ".join(f"{j} {v:.3f}" if v is not None else f"{j} never" for j, v in on.items())
            + "; transient extension before onset [deg]: "
            + ", ".join(f"{j} {largest_extension_deg(f6, j):.1f}" for j in JOINTS),
        )
    )
    return rows


def _fig5_rows(res: dict[str, Result]) -> list[Row]:
    s5 = stop_state(res["fig5-no-passive"])
    tol_a, tol_t = TOLERANCE["angle"], TOLERANCE["time"]
    rows: list[Row] = []
    rows.append(
        _num_row(
            "fig5-no-passive", "net change PIP", PAPER_FIG5["PIP"], s5.change_deg["PIP"], "deg", tol_a, "stop rule"
        )
    )
    for j in ("DIP", "MCP"):
        v = s5.change_deg[j]
        rows.append(
            Row(
                "fig5-no-passive",
                f"net change {j}",
                PAPER_FIG5[j],
                round(v, 3),
                "deg",
                f"extension, at most {EXTENSION_MAX_DEG:g}",
                bool(-EXTENSION_MAX_DEG <= v < 0.0),
                _fitted("fig5-no-passive"),
            )
        )
    rows.append(
        _num_row("fig5-no-passive", "time at stop", PAPER_FIG5["t"], s5.t, "s", tol_t, _fitted("fig5-no-passive"))
    )
    return rows


def _fig7_rows(res: dict[str, Result]) -> list[Row]:
    f6, f7 = res["fig6-passive"], res["fig7-no-proximal-pulleys"]
    s7 = stop_state(f7)
    tol_a, tol_t = TOLERANCE["angle"], TOLERANCE["time"]
    rows: list[Row] = []
    for j in JOINTS:
        rows.append(
            _num_row(
                "fig7-no-proximal-pulleys",
                f"final {j} minus Fig. 6 final",
                0.0,
                f7.angles_deg(-1)[j] - f6.angles_deg(-1)[j],
                "deg",
                tol_a,
                "predicted",
                "paper: final angles 'quite similar' to Fig. 6",
            )
        )
    rows.append(_num_row("fig7-no-proximal-pulleys", "time at stop", PAPER_FIG7_T_STOP, s7.t, "s", tol_t, "predicted"))
    for j in ("DIP", "PIP"):
        r7, r6 = mean_rate_deg_s(f7, j), mean_rate_deg_s(f6, j)
        rows.append(
            Row(
                "fig7-no-proximal-pulleys",
                f"mean rate {j} below Fig. 6",
                True,
                bool(r7 < r6),
                "bool",
                "exact",
                bool(r7 < r6),
                "predicted",
                f"{r7:.0f} vs {r6:.0f} deg/s",
            )
        )
    return rows


def _pulley_rows(res: dict[str, Result]) -> list[Row]:
    s6 = stop_state(res["fig6-passive"])
    rows: list[Row] = []
    np1 = res["no-pulleys-1x"]
    half = len(np1.time) // 2
    slack_frac = float(np.mean(np1["slack_FDP"][half:]))
    rows.append(
        Row(
            "no-pulleys-1x",
            "FDP slack (fraction of the second half of the run)",
            "slack",
            round(slack_frac, 3),
            "1",
            "> 0.5",
            bool(slack_frac > 0.5),
            "predicted",
        )
    )
    np2 = res["no-pulleys"]
    d_mcp = stop_state(np2).change_deg["MCP"] - s6.change_deg["MCP"]
    lo, hi = NO_PULLEYS_RANGE
    rows.append(
        Row(
            "no-pulleys",
            "net MCP change minus Fig. 6's (FDP 2x speed)",
            PAPER_NO_PULLEYS_MCP,
            round(d_mcp, 3),
            "deg",
            f"{lo:g} to {hi:g}",
            bool(lo <= d_mcp <= hi),
            "predicted",
            "paper: 'decreased by almost 10 deg'",
        )
    )
    return rows


def _sensitivity_rows(res: dict[str, Result]) -> list[Row]:
    rows: list[Row] = []
    base = stop_state(res["baseline-pip-stop"]).change_deg["MCP"]
    for name, paper in PAPER_SENSITIVITY.items():
        pct = 100.0 * (stop_state(res[name]).change_deg["MCP"] - base) / base
        sign_ok = (
            (abs(pct) <= SENSITIVITY_TOLERANCE) if paper == 0.0 else (math.copysign(1, pct) == math.copysign(1, paper))
        )
        rows.append(
            Row(
                name,
                "MCP flexion change vs baseline",
                paper,
                round(pct, 2),
                "%",
                SENSITIVITY_TOLERANCE,
                bool(sign_ok and abs(pct - paper) <= SENSITIVITY_TOLERANCE),
                "predicted",
                "paper 'negligible'" if paper == 0.0 else "",
            )
        )
    return rows


# ----------------------------------------------------------------------------------------------
# ambiguity study: the same geometry under each reading of the paper's text

AMBIGUITIES = [
    (
        "static_argument=relative, history_sign=paper",
        {"passive.static_argument": "relative", "passive.history_sign": "paper"},
    ),
    (
        "static_argument=relative, history_sign=damping",
        {"passive.static_argument": "relative", "passive.history_sign": "damping"},
    ),
    ("static_argument=own, history_sign=paper", {"passive.static_argument": "own", "passive.history_sign": "paper"}),
    (
        "static_argument=own, history_sign=damping",
        {"passive.static_argument": "own", "passive.history_sign": "damping"},
    ),
]


def ambiguity_jobs() -> list[tuple[str, dict[str, Any]]]:
    return [("fig6-passive", ov) for _, ov in AMBIGUITIES]


def ambiguity_rows(results: list[Result]) -> list[dict[str, Any]]:
    out = []
    for (label, _), r in zip(AMBIGUITIES, results):
        st = stop_state(r)
        out.append(
            {
                "reading": label,
                "t_stop": round(st.t, 4),
                "change_deg": {j: round(v, 2) for j, v in st.change_deg.items()},
            }
        )
    return out


# ----------------------------------------------------------------------------------------------
# figures and report


def _mark_paper(ax, r: Result, target: dict[str, float] | None) -> None:
    """The paper's angles at its stop time (initial angle plus its net change) as open markers."""
    from exufinger.visual import ANGLE_STYLES

    if target is None:
        return
    a0 = r.angles_deg(0)
    for j in ANGLE_STYLES:
        ax.plot(
            [target["t"]],
            [a0[j] + target[j]],
            "o",
            mfc="none",
            mec="k",
            ms=7,
            label="paper (net change at its stop)" if j == "DIP" else None,
        )
    ax.legend(fontsize=8)


RUN_FIGURES = {
    "fig5-no-passive": "Fig. 5",
    "fig6-passive": "Fig. 6",
    "fig7-no-proximal-pulleys": "Fig. 7",
    "fig8-stimulation": "Fig. 8",
}
"""The figures of one run each, by scenario, with the figure of the paper they compare with."""


def _pyplot() -> Any:
    """matplotlib.pyplot on the Agg backend (the report's figures need no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def run_figure(r: Result) -> bytes:
    """The figure of run ``r`` (one of :data:`RUN_FIGURES`), PNG."""
    from exufinger.visual import draw_posture, plot_angles

    name = r.scenario
    if name == "fig8-stimulation":
        return _stimulation_figure(r)
    fig, (ax1, ax2) = _pyplot().subplots(1, 2, figsize=(10, 4), gridspec_kw={"width_ratios": [1.4, 1]})
    plot_angles(r, ax=ax1)
    _mark_paper(ax1, r, {"fig6-passive": PAPER_FIG6, "fig5-no-passive": PAPER_FIG5}.get(name))
    ax1.set_title(f"{name} (paper {RUN_FIGURES[name]})")
    draw_posture(r.params, np.radians([r.angles_deg(-1)[j] for j in JOINTS]), ax=ax2)
    ax2.set_title(f"posture at t = {r.t_stop:.3f} s")
    fig.tight_layout()
    return figure_png(fig)


def sensitivity_figure(rows: list[Row]) -> bytes:
    """The sensitivity rows, paper beside model, PNG."""
    sens = [row for row in rows if row.scenario.startswith("sens-")]
    fig, ax = _pyplot().subplots(figsize=(8, 4))
    x = np.arange(len(sens))
    ax.bar(x - 0.2, [row.paper for row in sens], 0.4, label="paper", color="0.6")
    ax.bar(x + 0.2, [row.model for row in sens], 0.4, label="exufinger", color="tab:blue")
    ax.set_xticks(x, [row.scenario.replace("sens-", "") for row in sens], rotation=20)
    ax.set_ylabel("change of MCP flexion at PIP stop [%]")
    ax.axhline(0, color="k", lw=0.8)
    ax.set_title("Sensitivity: +50 % passive torque or joint radius")
    ax.legend()
    fig.tight_layout()
    return figure_png(fig)


def _stimulation_figure(r: Result) -> bytes:
    """Joint angles, muscle forces and the stimulation current of a stimulation run."""
    from exufinger.visual import plot_angles

    fig, (ax1, ax2) = _pyplot().subplots(2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [1.6, 1]})
    plot_angles(r, ax=ax1)
    ax1.set_title("fig8-stimulation (paper Fig. 8: 0 to 2 mA in 3 s, 1 s held, down in 3 s; 30 Hz)")
    for tn in r.tendons:
        ax2.plot(r.time, r[f"muscle_force_{tn}"], label=f"{tn} muscle force [N]")
    table = np.array(r.params.drive.table("FDS"), dtype=float)
    current = np.interp(r.time, table[:, 0], table[:, 1])
    ax2.plot(r.time, current, "k--", lw=1, label="stimulation current [mA]")
    ax2.set_xlabel("time [s]")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    return figure_png(fig)


def cell(v: Any) -> str:
    """A value as a cell of the report table."""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def report_markdown(
    rows: list[Row], ambiguity: list[dict[str, Any]], params: Params, elapsed: float, figures: list[Path]
) -> str:
    n_pass = sum(r.passed for r in rows)
    lines = [
        "# exufinger reproduction of Kamper, Hornby & Rymer (2002)",
        "",
        f"{n_pass} of {len(rows)} rows within tolerance. Generated by `exufinger reproduce` in {elapsed:.1f} s.",
        "Basis: *fitted* = calibrated on it (`exufinger calibrate`), *predicted* = not used in any fit, "
        "*stop rule* = fixed by the stop angle (80 deg).",
        "",
        "| scenario | quantity | paper | model | unit | tolerance | pass | basis | note |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.scenario} | {r.quantity} | {cell(r.paper)} | {cell(r.model)} | {r.unit} | "
            f"{cell(r.tolerance)} | {'PASS' if r.passed else '**FAIL**'} | {r.basis} | {r.note} |"
        )
    lines += [
        "",
        "## Readings of the paper's ambiguous text (Fig. 6, packaged geometry)",
        "",
        "| reading | time at stop [s] | DIP [deg] | PIP [deg] | MCP [deg] |",
        "|---|---|---|---|---|",
    ]
    for a in ambiguity:
        c = a["change_deg"]
        lines.append(f"| {a['reading']} | {a['t_stop']} | {c['DIP']} | {c['PIP']} | {c['MCP']} |")
    lines += [
        "",
        f"Paper Fig. 6: {PAPER_FIG6['t']:g} s, DIP {PAPER_FIG6['DIP']:g}, PIP {PAPER_FIG6['PIP']:g}, "
        f"MCP {PAPER_FIG6['MCP']:g}.",
        f"Packaged reading: static_argument={params.passive.static_argument}, "
        f"history_sign={params.passive.history_sign}.",
        "",
        "## Moment arms (joint radii) [mm]",
        "",
        "| tendon | joint | model | literature range | sources |",
        "|---|---|---|---|---|",
    ]
    lines += _moment_arm_section(params) + _mass_section(params)
    lines += ["", "## Figures", ""] + [f"![{p.stem}]({p.name})" for p in figures]
    lines += ["", "See docs/REPRODUCTION.md for the assumptions, the calibration and what remains different.", ""]
    return "\n".join(lines)


def _moment_arm_section(params: Params) -> list[str]:
    lines = []
    for t, j in LITERATURE:
        if t not in params.tendon:
            continue
        (lo, hi), src = bounds(t, j), literature_summary(t, j)
        lines.append(
            f"| {t} | {j} | {1e3 * params.tendon[t].moment_arm[j]:.2f} | {1e3 * lo:.1f}-{1e3 * hi:.1f} | {src} |"
        )
    return lines


def _mass_section(params: Params) -> list[str]:
    from exufinger.model.geometry import comparison

    lines = [
        "",
        "## Segment mass and inertia: Table 1 against the paper's geometric description",
        "",
        "Frusta (proximal, middle) and a cylinder (distal) at the paper's 1.1 g/cm^3; the end diameters are "
        "exufinger's assumption (the paper does not report them).",
        "",
        "| segment | mass Table 1 [g] | mass geometry [g] | inertia Table 1 [g cm^2] | inertia geometry [g cm^2] "
        "| centre of mass model [mm] | centre of mass geometry [mm] |",
        "|---|---|---|---|---|---|---|",
    ]
    for g in comparison(params):
        lines.append(
            f"| {g['segment']} | {g['mass_table_g']:.2f} | {g['mass_geometry_g']:.2f} | "
            f"{g['inertia_table_gcm2']:.2f} | {g['inertia_geometry_gcm2']:.2f} | {g['com_param_mm']:.1f} | "
            f"{g['com_geometry_mm']:.1f} |"
        )
    return lines


PAPER_GROUPS = ("reproduction", "stimulation")
"""The scenario groups the reproduction runs: the paper's simulations and its stimulation experiment."""
FIGURES = ("fig5-no-passive", "fig6-passive", "fig7-no-proximal-pulleys", "fig8-stimulation", "sensitivity")
"""The figures of the report (PNG files of these names)."""
OUTPUT_PATTERNS = (
    "REPORT.md",
    "reproduction.json",
    *(f"{name}.png" for name in FIGURES),
    *(f"runs/{name}.csv" for group in PAPER_GROUPS for name in scenarios.names(group)),
)
"""Everything ``reproduce`` writes into its output folder (the folder is replaced as a whole)."""


def reproduce(
    out: str | Path = "reproduction", params: Params | None = None, workers: int = 2, figures: bool = True
) -> list[Row]:
    """Run every scenario and the ambiguity study and write REPORT.md, reproduction.json, the figures and
    runs/*.csv to ``out``, replacing it as a whole (see :class:`exufinger.simulation.files.ResultFolder`:
    a failed or interrupted run leaves the previous folder; a folder holding other files is refused
    before anything runs)."""
    t0 = time.perf_counter()
    output = ResultFolder(out, OUTPUT_PATTERNS, "reproduce")
    output.check()
    base = params if params is not None else default_params()
    names = [n for group in PAPER_GROUPS for n in scenarios.names(group)]
    jobs: list[tuple[str, dict[str, Any] | None]] = [(n, None) for n in names]
    jobs += ambiguity_jobs()
    # while the other runs go on, each run's CSV text and figure are made as it ends; they are written at the
    # end, so that a killed run leaves no partial folder
    csv: dict[str, str] = {}
    pictures: dict[str, bytes] = {}

    def early(i: int, r: Result) -> None:
        if i < len(names):
            csv[r.scenario] = r.csv_text()
            if figures and r.scenario in RUN_FIGURES:
                pictures[r.scenario] = run_figure(r)

    results = run_all(base, jobs, workers, on_result=early)
    res = {r.scenario: r for r in results[: len(names)]}
    rows = build_rows(res)
    amb = ambiguity_rows(results[len(names) :])
    if figures:
        pictures["sensitivity"] = sensitivity_figure(rows)
    with output as folder:
        figs = [write_bytes_atomic(folder / f"{name}.png", pictures[name]) for name in FIGURES if name in pictures]
        for name, text in csv.items():
            write_atomic(folder / "runs" / f"{name}.csv", text)
        elapsed = round(time.perf_counter() - t0, 1)  # the same number in the report and the record
        write_atomic(folder / "REPORT.md", report_markdown(rows, amb, base, elapsed, figs))
        stimulation = {
            name: stimulation_measures(r) for name, r in res.items() if name in scenarios.names("stimulation")
        }
        record = {
            "rows": [r.to_json() for r in rows],
            "ambiguity": amb,
            "stimulation": stimulation,
            "elapsed_s": elapsed,
        }
        write_atomic(folder / "reproduction.json", json.dumps(record, indent=2) + "\n")
    return rows
