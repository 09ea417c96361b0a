"""Regenerate the blocks of the docs that are derived from code or from generated results.

A block sits between ``<!-- BEGIN generated: NAME -->`` and ``<!-- END generated: NAME -->``; its text is
made by ``BLOCKS[NAME]``. Measured numbers come from committed generated files
(``docs/reproduction/reproduction.json``, written by ``exufinger reproduce --out docs/reproduction``), never
typed by hand.

    python docs/generate.py           # rewrite every block in place
    python docs/generate.py --check   # exit 1 and name the stale blocks (tests/test_docs.py runs this)
"""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path
from typing import Callable

from exufinger.cosim.instance import FmuCore
from exufinger.cosim.variables import fmu_default_params, fmu_variables
from exufinger.params import JOINTS
from exufinger.simulation.signals import signal_table_markdown
from exufinger.studies.reproduce import cell
from exufinger.studies.targets import PAPER_FIG6

ROOT = Path(__file__).resolve().parent.parent
REPRODUCTION = ROOT / "docs" / "reproduction" / "reproduction.json"
BLOCK = re.compile(
    r"(<!-- BEGIN generated: (?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- END generated: (?P=name) -->)", re.S
)


def _reproduction() -> dict:
    return json.loads(REPRODUCTION.read_text(encoding="utf-8"))


def reproduction_table() -> str:
    """Every row of the committed reproduction, paper beside model (README)."""
    rows = _reproduction()["rows"]
    lines = [
        f"{sum(r['pass'] for r in rows)} of {len(rows)} rows are within tolerance "
        f"(from docs/reproduction/reproduction.json):",
        "",
        "| scenario | quantity | paper | exufinger | unit | tolerance | |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        basis = " (fitted)" if r["fitted"] else (" (stop rule)" if r["basis"] == "stop rule" else "")
        model = f"{cell(r['model'])}{basis}"
        lines.append(
            f"| {r['scenario']} | {r['quantity']} | {cell(r['paper'])} | "
            f"{model if r['pass'] else '**' + model + '**'} | {r['unit']} | {cell(r['tolerance'])} | "
            f"{'pass' if r['pass'] else '**fail**'} |"
        )
    return "\n".join(lines) + "\n"


def reproduction_count() -> str:
    """How many rows of the committed reproduction are within tolerance (docs/REPRODUCTION.md)."""
    rows = _reproduction()["rows"]
    return f"Summary: {sum(r['pass'] for r in rows)} of {len(rows)} rows within tolerance.\n"


def _row(rows: list[dict], scenario: str, quantity: str) -> dict:
    return next(r for r in rows if r["scenario"] == scenario and r["quantity"] == quantity)


def _unit(row: dict) -> str:
    """`` <unit>`` after a row's value, nothing for the units a value carries in itself (a joint, yes/no, a
    fraction)."""
    return "" if row["unit"] in ("", "1", "bool", "joint") else f" {row['unit']}"


def _signed(value: float, digits: int = 1) -> str:
    return f"{value:+.{digits}f}" if round(value, digits) != 0 else f"{0:.{digits}f}"


def reproduction_results() -> str:
    """The headline results of the committed reproduction in words, and the rows outside tolerance
    (docs/REPRODUCTION.md)."""
    rows = _reproduction()["rows"]

    def model(scenario: str, quantity: str) -> float:
        return _row(rows, scenario, quantity)["model"]

    def paper(scenario: str, quantity: str) -> float:
        return _row(rows, scenario, quantity)["paper"]

    fig6 = {j: model("fig6-passive", f"net change {j}") for j in ("DIP", "PIP", "MCP")}
    p6 = {j: paper("fig6-passive", f"net change {j}") for j in ("DIP", "PIP", "MCP")}
    spread = model("fig6-passive", "spread of the flexion onsets (sustained positive velocity)")
    fig7 = [abs(model("fig7-no-proximal-pulleys", f"final {j} minus Fig. 6 final")) for j in JOINTS]
    sens = [(j, q) for j in ("dip", "pip", "mcp") for q in ("torque", "radius")]
    sens_model = ", ".join(
        f"{j.upper()} {q} {_signed(model(f'sens-{j}-{q}', 'MCP flexion change vs baseline'))}" for j, q in sens
    )
    sens_paper = ", ".join(cell(paper(f"sens-{j}-{q}", "MCP flexion change vs baseline")) for j, q in sens)
    fig5_model = ", ".join(f"{j} {_signed(model('fig5-no-passive', f'net change {j}'))}" for j in JOINTS)
    fig5_paper = ", ".join(_signed(paper("fig5-no-passive", f"net change {j}"), 0) for j in JOINTS)
    lines = [
        f"- **Fig. 6**: DIP {fig6['DIP']:.1f} / PIP {fig6['PIP']:.1f} / MCP {fig6['MCP']:.1f} deg at "
        f"{model('fig6-passive', 'time at stop'):.3f} s (paper {cell(p6['DIP'])} / {cell(p6['PIP'])} / "
        f"{cell(p6['MCP'])} at {cell(paper('fig6-passive', 'time at stop'))} s); DIP and PIP faster than MCP; "
        f"all three start within {spread * 1e3:.0f} ms.",
        f"- **Fig. 7**: final angles within {math.ceil(max(fig7))} deg of Fig. 6's, DIP and PIP slower; stop at "
        f"{model('fig7-no-proximal-pulleys', 'time at stop'):.3f} s (paper "
        f"{cell(paper('fig7-no-proximal-pulleys', 'time at stop'))} s).",
        f"- **Sensitivity** (% change of MCP flexion): {sens_model} (paper, in the same order: {sens_paper}).",
        f"- **Fig. 5**: net changes {fig5_model} deg at {model('fig5-no-passive', 'time at stop'):.3f} s (paper "
        f"{fig5_paper} deg at {cell(paper('fig5-no-passive', 'time at stop'))} s).",
        "",
        "Outside tolerance:",
        "",
    ]
    for r in rows:
        if not r["pass"]:
            note = f"; {r['note']}" if r["note"] else ""
            lines.append(
                f"- {r['scenario']}, {r['quantity']}: {cell(r['model'])} against the paper's {cell(r['paper'])}"
                f"{_unit(r)}{note}"
            )
    return "\n".join(lines) + "\n"


CALIBRATIONS = ROOT / "docs" / "calibration" / "calibrations.json"
READINGS = ("relative, paper", "relative, damping", "own, paper", "own, damping")
"""The cases of docs/calibrations.py that calibrate under each reading of eq. (1) (static argument, sign)."""


def _calibrations() -> dict:
    return json.loads(CALIBRATIONS.read_text(encoding="utf-8"))


def _arms_mm(case: dict) -> str:
    a = case["arms_m"]
    return (
        f"{a['FDS']['MCP'] * 1e3:.2f} / {a['FDS']['PIP'] * 1e3:.2f}, "
        f"{a['FDP']['MCP'] * 1e3:.2f} / {a['FDP']['PIP'] * 1e3:.2f} / {a['FDP']['DIP'] * 1e3:.2f}"
    )


def _at_stop(case: dict, scenario: str = "fig6-passive") -> str:
    st = case["at_stop"][scenario]
    c = st["change_deg"]
    return f"t = {st['t']:.3f} s, MCP {c['MCP']:.1f} / PIP {c['PIP']:.1f} / DIP {c['DIP']:.1f} deg"


def _passed(case: dict) -> str:
    rows = case["rows"]
    return f"{sum(r['pass'] for r in rows)} of {len(rows)}"


def _failures(case: dict) -> str:
    failed = [r for r in case["rows"] if not r["pass"]]
    return "; ".join(f"{r['scenario']} {r['quantity']}: {cell(r['model'])}{_unit(r)}" for r in failed) or "none"


def calibration_readings() -> str:
    """The calibration under each reading of eq. (1), and what each predicts (docs/REPRODUCTION.md)."""
    cal = _calibrations()
    lines = [
        "From docs/calibration/calibrations.json (`python docs/calibrations.py`):",
        "",
        "| reading | calibrated arms FDS MCP/PIP, FDP MCP/PIP/DIP [mm] | Fig. 6 at stop | "
        "length-drive rows passed with these arms |",
        "|---|---|---|---|",
    ]
    for name in READINGS:
        label = f"**{name} (default)**" if name == READINGS[0] else name
        case = cal[name]
        lines.append(f"| {label} | {_arms_mm(case)} | {_at_stop(case)} | {_passed(case)} |")
    own = [cal[n]["at_stop"]["fig6-passive"]["change_deg"] for n in READINGS if n.startswith("own")]
    too_much = [c["MCP"] - PAPER_FIG6["MCP"] for c in own]
    too_little = [PAPER_FIG6["DIP"] - c["DIP"] for c in own]
    bound = sorted({k for n in READINGS if n.startswith("own") for k in cal[n]["at_bound"]})
    lines += [
        "",
        f"Under `own` the MCP flexes {min(too_much):.0f}-{max(too_much):.0f} deg more than the paper's "
        f"{PAPER_FIG6['MCP']:g} and the DIP {min(too_little):.0f}-{max(too_little):.0f} deg less than its "
        f"{PAPER_FIG6['DIP']:g}, with {', '.join(bound)} at a literature bound.",
        "",
        "Rows outside tolerance, per reading, with its own calibrated arms:",
        "",
        *(f"- {name}: {_failures(cal[name])}" for name in READINGS),
    ]
    return "\n".join(lines) + "\n"


def calibration_result() -> str:
    """What the packaged calibration gives at the Fig. 6 stop (docs/REPRODUCTION.md)."""
    case = _calibrations()[READINGS[0]]
    return f"Result ({case['nfev']} simulations of Fig. 6): {_at_stop(case)}.\n"


def calibration_alternatives() -> str:
    """The order-constrained fit and the Fig. 5 + Fig. 6 fit (docs/REPRODUCTION.md)."""
    cal = _calibrations()
    ordered, both = cal["ordered"], cal["fig5 and fig6"]
    holds = ", ".join(f"{o} {'holds' if ok else 'VIOLATED'}" for o, ok in ordered["order_constraints"].items())
    return (
        "\n".join(
            [
                f"- **With the order constraint** (`--order 'FDP.PIP>FDS.PIP'`): arms {_arms_mm(ordered)} mm"
                f" ({', '.join(ordered['at_bound']) or 'none'} at a bound; {holds}); Fig. 6 {_at_stop(ordered)}; "
                f"{_passed(ordered)} length-drive rows pass (outside tolerance: {_failures(ordered)}).",
                f"- **Fitted to Fig. 5 and Fig. 6** (`--fit fig6-passive fig5-no-passive --start-from-params`): arms "
                f"{_arms_mm(both)} mm; Fig. 6 {_at_stop(both)}; Fig. 5 {_at_stop(both, 'fig5-no-passive')}; "
                f"{_passed(both)} length-drive rows pass (outside tolerance: {_failures(both)}).",
                f"- **The packaged fit** (Fig. 6 only): {_passed(cal[READINGS[0]])} (outside tolerance: "
                f"{_failures(cal[READINGS[0]])}).",
            ]
        )
        + "\n"
    )


POPULATION = ROOT / "docs" / "population" / "population.json"


def _population() -> dict:
    return json.loads(POPULATION.read_text(encoding="utf-8"))


def population_changes() -> str:
    """The spread of the net joint changes and stop times of the recorded population (docs/POPULATION.md)."""
    pop = _population()
    st, nominal = pop["stats"], pop["nominal"]
    failed = "no failed run" if st["failed"] == 0 else f"{st['failed']} failed runs"
    lines = [
        f"From docs/population/population.json (`python docs/population.py`; n = {st['n']}, seed {pop['seed']}, "
        f"{failed}). Net change from the initial posture at the stop, deg:",
        "",
        "| joint | mean | SD | 5 % | median | 95 % | min | max | nominal finger |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for j in JOINTS:
        s = st[j]
        cells = " | ".join(f"{s[k]:.2f}" for k in ("mean", "sd", "p5", "median", "p95", "min", "max"))
        lines.append(f"| {j} | {cells} | {nominal['change_deg'][j]:.2f} |")
    t = st["t_stop"]
    lines += [
        "",
        f"Stop time: {t['mean']:.3f} s mean, SD {t['sd']:.3f} s, 5-95 % {t['p5']:.3f}-{t['p95']:.3f} s, "
        f"range {t['min']:.3f}-{t['max']:.3f} s (nominal {nominal['t_stop']:.3f} s).",
    ]
    return "\n".join(lines) + "\n"


def _stopping_joint(stats: dict) -> str:
    """The joint whose stop angle ended most runs of the population."""
    return max(stats["stopped_by"], key=stats["stopped_by"].get)


def population_reading() -> str:
    """Which joint stopped the runs and the 90 % ranges of the others, in words (docs/POPULATION.md)."""
    st = _population()["stats"]
    ran = st["n"] - st["failed"]
    stopper = _stopping_joint(st)
    count = st["stopped_by"][stopper]
    who = f"In all {ran} fingers" if count == ran else f"In {count} of {ran} fingers"
    others = [j for j in JOINTS if j != stopper]
    width = {j: st[j]["p95"] - st[j]["p5"] for j in others}
    share = {j: 100 * width[j] / st[j]["mean"] for j in others}
    a, b = others
    return (
        f"- **{stopper}.** {who} the {stopper} reached the stop angle first, so the stop rule fixes its net "
        f"change. Its spread (SD {st[stopper]['sd']:.2f} deg) is only where the 1 ms output sampling catches "
        f"the crossing.\n"
        f"- **{a} and {b}.** These are the informative spreads. The 90 % range (5 % to 95 %) is {width[a]:.1f} deg "
        f"for the {a} and {width[b]:.1f} deg for the {b}, {share[a]:.0f} % and {share[b]:.0f} % of their mean net "
        f"changes. Every finger flexes all three joints, the paper's main finding.\n"
    )


def _sampled_label(key: str) -> str:
    part = key.split(".")
    return f"{part[1]} damping B" if part[0] == "passive" else f"{part[1]} length"


def population_correlation() -> str:
    """Pearson r of each sampled quantity with the net changes, strongest first (docs/POPULATION.md)."""
    st = _population()["stats"]
    joints = [j for j in JOINTS if j != _stopping_joint(st)]
    corr = sorted(st["correlation"].items(), key=lambda kv: -max(abs(kv[1][j]) for j in joints))
    lines = [f"| sampled | {' | '.join(joints)} |", "| --- |" + " --- |" * len(joints)]
    lines += [f"| {_sampled_label(k)} | {' | '.join(f'{r[j]:+.2f}' for j in joints)} |" for k, r in corr]
    return "\n".join(lines) + "\n"


def reproduction_time() -> str:
    """How long the committed reproduction took (README)."""
    return (
        f"The committed copy took {_reproduction()['elapsed_s']:.1f} s on 2 cores "
        f"(`elapsed_s` of docs/reproduction/reproduction.json).\n"
    )


def fmu_variables_table() -> str:
    """Every FMU variable with its value reference, start value and unit (docs/FMU.md)."""
    core = FmuCore(fmu_default_params())
    lines = [
        "| vr (FMI 2) | name | causality | variability | type | unit | start | meaning |",
        "|---|---|---|---|---|---|---|---|",
        "| (FMI 3: 0) | `time` | independent | continuous | Float64 | s |  | simulation time (FMI 3 only) |",
    ]
    for vr, v in enumerate(fmu_variables(fmu_default_params())):
        start = core.values.get(v.name, core.inputs.get(v.name, "")) if v.causality != "output" else ""
        start = str(start).lower() if isinstance(start, bool) else (f"{start:g}" if isinstance(start, float) else start)
        lines.append(
            f"| {vr} | `{v.name}` | {v.causality} | {v.variability} | {v.type} | {v.unit} | {start} | {v.description} |"
        )
    return "\n".join(lines) + "\n"


def reference_agreement_table() -> str:
    """Exudyn against the independent reference, every scenario (docs/VERIFICATION.md)."""
    record = json.loads((ROOT / "docs" / "verification" / "reference_agreement.json").read_text(encoding="utf-8"))
    lines = [
        f"Measured with exufinger {record['exufinger']} by `python docs/verification/measure.py` "
        f"(docs/verification/reference_agreement.json):",
        "",
        "| scenario | MCP | PIP | DIP | stop reference / Exudyn [s] |",
        "|---|---|---|---|---|",
    ]
    for name, row in record["scenarios"].items():
        d = row["max_difference_deg"]
        lines.append(
            f"| {name} | {d['MCP']:.5f} | {d['PIP']:.5f} | {d['DIP']:.5f} | "
            f"{row['t_stop_reference']:.3f} / {row['t_stop_exufinger']:.3f} |"
        )
    worst = max(max(r["max_difference_deg"].values()) for r in record["scenarios"].values())
    lines += ["", f"Largest difference over every scenario and joint: {worst:.4f} deg."]
    return "\n".join(lines) + "\n"


def stimulation_table() -> str:
    """What each stimulation scenario of the committed reproduction gives (docs/MUSCLE.md)."""
    record = _reproduction()["stimulation"]
    lines = [
        "From docs/reproduction/reproduction.json (`stimulation`), while the current rises and is held (0 to 4 s):",
        "",
        "| scenario | onsets MCP / PIP / DIP [s] | spread [s] | peak rate MCP / PIP / DIP [deg/s] | "
        "largest flexion MCP / PIP / DIP [deg] |",
        "|---|---|---|---|---|",
    ]
    for name, m in record.items():
        on = " / ".join("never" if m["onsets_s"][j] is None else f"{m['onsets_s'][j]:.3f}" for j in JOINTS)
        rate = " / ".join(f"{m['peak_rate_deg_s'][j]:.1f}" for j in JOINTS)
        flex = " / ".join(f"{m['flexion_deg'][j]:.1f}" for j in JOINTS)
        lines.append(f"| {name} | {on} | {m['onset_spread_s']:.3f} | {rate} | {flex} |")
    return "\n".join(lines) + "\n"


def validation_summary() -> str:
    """Each check of the committed validation report, per preset (docs/PARAMS.md)."""
    record = json.loads((ROOT / "docs" / "validation" / "validation.json").read_text(encoding="utf-8"))
    checks = record["checks"]
    presets = list(dict.fromkeys(c["preset"] for c in checks))
    lines = [
        "From docs/validation/validation.json:",
        "",
        "| data set | quantity | published | " + " | ".join(presets) + " |",
        "|---|---|---|" + "---|" * len(presets),
    ]
    for c in [c for c in checks if c["preset"] == presets[0]]:
        cells = []
        for preset in presets:
            m = next(x for x in checks if x["preset"] == preset and x["quantity"] == c["quantity"])
            cells.append(f"{cell(m['model'])} ({'pass' if m['passed'] else '**fail**'})")
        lines.append(f"| {c['data_set']} | {c['quantity']} | {cell(c['published'])} | " + " | ".join(cells) + " |")
    totals = ", ".join(
        f"{p} {sum(c['passed'] for c in checks if c['preset'] == p)} of {sum(c['preset'] == p for c in checks)}"
        for p in presets
    )
    lines += ["", f"Passed: {totals}."]
    return "\n".join(lines) + "\n"


BENCHMARKS = ROOT / "docs" / "performance" / "benchmarks.json"


def performance_figures() -> str:
    """The measured figures of the committed benchmark run (docs/PERFORMANCE.md)."""
    b = json.loads(BENCHMARKS.read_text(encoding="utf-8"))
    m, steps, sim, rep, fmu, sw = (b[k] for k in ("machine", "step_cost", "simulate", "reproduce", "fmu", "sweep"))
    targets = b["targets"]
    v = steps["variants"]

    def step(name: str) -> str:
        iterations = v[name]["newton_iterations_per_step"]
        return f"{v[name]['us_per_step']:.1f} µs ({iterations:.2f} Newton iterations per step)"

    def met(key: str) -> str:
        t = targets[key]
        return "yes" if t["met"] else ("**no**" if t["met"] is False else "not measured")

    def rtf(name: str, form: str = "do_step") -> str:
        r = fmu[name][form]
        return f"{r['us_per_step']:.0f} µs per doStep, RTF {r['real_time_factor']:.1f}"

    def accuracy(name: str) -> str:
        a = fmu[name].get("accuracy")
        return f" (ramp comparison {a['max_deviation_deg']:.3f} deg, target {a['target_deg']:g})" if a else ""

    def empty(form: str) -> str:
        r = fmu["empty"][form]
        return f"{r['us_per_step']:.1f} µs (RTF {r['real_time_factor']:.0f})"

    mpi = sw["mpi_2_workers"]
    mpi_text = (
        f"{mpi['simulations_per_s']:.2f} simulations/s"
        if "simulations_per_s" in mpi
        else mpi.get("skipped", mpi.get("error", "not measured"))
    )
    rows = [
        ("cost per step, Python user functions", step("python"), "", ""),
        ("cost per step, symbolic user functions", step("symbolic"), "", ""),
        ("cost per step, symbolic with moment-arm ropes", step("symbolic_moment_arm"), "", ""),
        (
            "cost per step, symbolic with moment-arm ropes on the kinematic tree",
            step("symbolic_moment_arm_tree"),
            "",
            "",
        ),
        ("cost per step, engine floor (reeving ropes)", step("floor"), "", ""),
        ("symbolic / floor", f"**{steps['ratio_symbolic_to_floor']:.2f}** (ratio of medians "
         f"{steps['ratio_symbolic_to_floor_of_medians']:.2f})", targets["step_cost_ratio_symbolic_to_floor"]["target"],
         met("step_cost_ratio_symbolic_to_floor")),
        ("`simulate(\"fig6-passive\")`, reference numerics (Python) / the same with symbolic functions / "
         "defaults (fast numerics) / FMU numerics",
         " / ".join(f"{sim[k]['wall_s']:.2f} s" for k in ("python", "symbolic", "defaults", "fmu_numerics"))
         + f" (defaults: {sim['defaults']['max_deviation_from_python_deg']:.1e} deg from the reference, FMU "
         f"numerics: {sim['fmu_numerics']['max_deviation_from_python_deg']:.1e} deg)", "", ""),
        ("`exufinger reproduce`, defaults (fast numerics) / `--numerics reference`",
         f"**{rep['defaults']['wall_s']:.1f} s** / {rep['reference']['wall_s']:.1f} s",
         targets["reproduce_wall_s"]["target"] + " s", met("reproduce_wall_s")),
        ("FMU as built, doStep only", rtf("finger") + accuracy("finger"),
         "RTF " + targets["fmu_real_time_factor"]["target"], met("fmu_real_time_factor")),
        ("the same, with inputs set and all outputs read each step", rtf("finger", "with_io"),
         "RTF " + targets["fmu_real_time_factor_with_io"]["target"], met("fmu_real_time_factor_with_io")),
        ("FMU as built, driven by its muscles (excitation 0.03), doStep only / with inputs and outputs",
         f"{rtf('finger_excitation')} / RTF {fmu['finger_excitation']['with_io']['real_time_factor']:.1f}", "", ""),
        ("FMU with a rigid body per phalanx (`simulation.chain = bodies`), doStep only / with inputs and outputs",
         f"{rtf('finger_bodies')}{accuracy('finger_bodies')} / "
         f"RTF {fmu['finger_bodies']['with_io']['real_time_factor']:.1f}", "", ""),
        ("FMU with the reeving ropes, doStep only", f"{rtf('finger_reeving')}{accuracy('finger_reeving')}", "", ""),
        ("FMU with the reference numerics, doStep only",
         rtf("finger_reference_numerics") + accuracy("finger_reference_numerics"), "", ""),
        ("FMU symbolic, fixed 0.1 ms steps, reeving ropes, doStep only",
         f"{rtf('finger_symbolic_fixed')}{accuracy('finger_symbolic_fixed')}", "", ""),
        ("empty FMU, doStep only / with the same inputs and outputs",
         f"{empty('do_step')} / {empty('with_io')}", "", ""),
        ("sweep, 1 worker / 2 workers (multiprocessing)", f"{sw['workers_1']['simulations_per_s']:.2f} / "
         f"{sw['workers_2']['simulations_per_s']:.2f} simulations/s: **{sw['speedup_2_workers']:.2f}x**",
         targets["sweep_speedup_2_workers"]["target"] + "x", met("sweep_speedup_2_workers")),
        ("sweep, 2 MPI workers (`mpiexec -n 3`)", mpi_text, "", ""),
        *_peer_rows(b.get("peer", {}), targets),
    ]  # fmt: skip
    load = f"load average {m['load_average_start'][0]} at the start, {m['load_average_end'][0]} at the end"
    if "python_loop_ms_start" in m:
        load += (
            f", machine speed `sum(range(10**6))` {m['python_loop_ms_start']:.1f} ms at the start and "
            f"{m['python_loop_ms_end']:.1f} ms at the end"
        )
    lines = [
        f"From docs/performance/benchmarks.json: exufinger {m['exufinger']}, {m['cpus']} CPUs, Python {m['python']}, "
        f"Exudyn {m['exudyn']}, {load}; `{b['command']}` ({b['total_wall_s']:.0f} s in all).",
        "",
        "| figure | measured | target | met? |",
        "| --- | --- | --- | --- |",
    ]
    lines += [f"| {a} | {b_} | {c} | {d} |" for a, b_, c, d in rows]
    return "\n".join(lines) + "\n"


def _peer_rows(peer: dict, targets: dict) -> list[tuple[str, str, str, str]]:
    """The MuJoCo rows of the performance table (benchmarks/bench_mujoco.py)."""
    if "step_0.1ms" not in peer:
        return [("MuJoCo peer", peer.get("skipped", "not measured"), "", "")]
    rows = []
    for label, key in (("0.1 ms", "step_0.1ms"), ("1 ms", "step_1ms")):
        c = peer[key]
        rows.append(
            (
                f"MuJoCo {peer['mujoco']} (implicitfast, {label}) cost per simulated second, Fig. 6",
                f"{c['mujoco_cost_s_per_simulated_s']:.4f} s ({c['mujoco_max_deviation_deg']:.3f} deg from exufinger's "
                f"reference run)",
                "",
                "",
            )
        )
    c, t = peer["step_0.1ms"], targets.get("peer_ratio_fast_to_mujoco", {})
    met = "yes" if t.get("met") else ("**no**" if t.get("met") is False else "not measured")
    rows.append(
        (
            "exufinger defaults (fast numerics) / reference numerics, cost per simulated second",
            f"{c['exufinger_fast_cost_s_per_simulated_s']:.4f} s ({c['exufinger_fast_max_deviation_deg']:.1e} deg; "
            f"first run in a process {c.get('exufinger_fast_first_run_cost_s_per_simulated_s', math.nan):.4f} s) / "
            f"{c['exufinger_reference_cost_s_per_simulated_s']:.3f} s",
            "",
            "",
        )
    )
    rows.append(
        (
            "exufinger defaults / MuJoCo at 0.1 ms",
            f"**{c['ratio_fast_to_mujoco']:.2f}** (reference numerics: {c['ratio_reference_to_mujoco']:.1f})",
            t.get("target", "<= 1"),
            met,
        )
    )
    return rows


def scaling_table() -> str:
    """How the cost grows (the ``scaling`` section of the committed benchmark run; docs/PERFORMANCE.md)."""
    b = json.loads(BENCHMARKS.read_text(encoding="utf-8"))
    sc, targets = b["scaling"], b["targets"]
    lines = [
        "From docs/performance/benchmarks.json, the packaged fast numerics (symbolic, moment-arm ropes wherever "
        "the routing allows them, adaptive steps):",
        "",
        f"| `{sc['simulated_time']['scenario']}` to t_end [s] | wall [s] | wall per simulated second [s] |",
        "| --- | --- | --- |",
    ]
    lines += [
        f"| {r['simulated_s']:g} | {r['wall_s']:.3f} | {r['wall_per_simulated_s']:.3f} |"
        for r in sc["simulated_time"]["rows"]
    ]
    sw = sc["sweep_size"]
    lines += [
        "",
        f"| sweep of `{sw['scenario']}`: points | workers | wall [s] | simulations/s |",
        "| --- | --- | --- | --- |",
    ]
    lines += [
        f"| {r['points']} | {r['workers']} | {r['wall_s']:.3f} | {r['simulations_per_s']:.1f} |" for r in sw["rows"]
    ]
    t = targets.get("sweep_16_outside_share", {})
    met = "met" if t.get("met") else ("**not met**" if t.get("met") is False else "not measured")
    lines += [
        "",
        f"One run alone takes {sw['single_run_s']:.3f} s; a whole serial sweep of {sw['outside_points']} points "
        f"(checking the points, running them, writing its files) takes {sw['whole_serial_sweep_s']:.2f} s, "
        f"{100 * sw['outside_share_serial']:.0f} % of it outside the simulations (outside `run_params`, timed within "
        f"the sweep; the median of the repeats; target {t.get('target', '< 0.1')}: {met}). MPI workers: the sweep "
        f"rows of the table above.",
    ]
    return "\n".join(lines) + "\n"


def step_breakdown() -> str:
    """Where one FMU communication step's time goes (the ``breakdown`` and ``fmu`` sections of the committed
    benchmark run; docs/PERFORMANCE.md)."""
    b = json.loads(BENCHMARKS.read_text(encoding="utf-8"))
    d, fmu = b["breakdown"], b["fmu"]
    finger, empty = fmu["finger"], fmu["empty"]
    total = d["do_step_us"]
    per_call = finger["with_io"]["us_per_step"] - finger["do_step"]["us_per_step"] - d["outputs_us"]
    n_in, n_out = finger["with_io"]["inputs_set"], finger["with_io"]["outputs_read"]
    rows = [
        ("Exudyn `SolveSteps` (implicit steps and the Python pre-step function)", d["solve_steps_us"]),
        ("fault checks (`Sampler.check`: plausibility, routing range)", d["checks_us"]),
        ("rest of `FingerCoSim.do_step` in Python (drive reconstruction, step-size control)", d["python_other_us"]),
    ]
    lines = [
        f"From docs/performance/benchmarks.json: `FingerCoSim` in process, FMU numerics, {d['steps']} communication "
        f"steps of {1e3 * d['communication_step_s']:g} ms from t = 0 ({d['integration_steps_per_do_step']:.2f} "
        f"integration steps and {d['newton_iterations_per_do_step']:.2f} Newton iterations per communication step).",
        "",
        "| part of one communication step | µs | share of doStep |",
        "| --- | --- | --- |",
    ]
    lines += [f"| {label} | {us:.1f} | {100 * us / total:.0f} % |" for label, us in rows]
    lines += [
        f"| **doStep in process** | **{total:.1f}** | 100 % |",
        f"| computing every output once (a master that reads them) | {d['outputs_us']:.1f} | |",
        f"| pythonfmu and fmpy per doStep (the empty FMU) | {empty['do_step']['us_per_step']:.1f} | |",
        f"| pythonfmu and fmpy setting {n_in} inputs and reading {n_out} outputs, one call each (FMU `with_io` "
        f"minus doStep minus outputs) | {per_call:.1f} | |",
        "",
        f"Through fmpy the FMU as built took {finger['do_step']['us_per_step']:.0f} µs per doStep and "
        f"{finger['with_io']['us_per_step']:.0f} µs with its inputs set and every output read. The engine floor "
        f"(no Python user function, reeving ropes, fixed 0.1 ms steps) is "
        f"{b['step_cost']['variants']['floor']['us_per_step']:.1f} µs per integration step.",
    ]
    return "\n".join(lines) + "\n"


def fmu_cost_table() -> str:
    """The FMU rows of the committed benchmark run (docs/FMU.md)."""
    bench = json.loads(BENCHMARKS.read_text(encoding="utf-8"))
    fmu, targets, machine = bench["fmu"], bench["targets"], bench["machine"]
    labels = {
        "finger": "as built (symbolic, adaptive steps, Newton 1e-5, moment-arm ropes, kinematic tree)",
        "finger_bodies": "the same with a rigid body per phalanx (`simulation.chain = bodies`)",
        "finger_excitation": "as built, driven by its muscles (`drive = excitation`, both excitations 0.03)",
        "finger_reeving": "the same with the reeving ropes (`simulation.rope_model = reeving`, for pulley removal)",
        "finger_reference_numerics": "reference numerics (Python user functions, fixed 0.1 ms steps, reeving ropes)",
        "empty": "empty FMU with the same inputs and outputs",
    }
    steps = round(fmu["simulated_s"] / fmu["communication_step_s"])
    lines = [
        f"From docs/performance/benchmarks.json (`python benchmarks/run.py --out docs/performance/benchmarks.json`): "
        f"{steps} communication steps of {fmu['communication_step_s'] * 1e3:g} ms from t = 0 under fmpy, FMI 2, "
        f"each FMU in its own process, best of {fmu['repeat']}, on a {machine['cpus']}-core machine:",
        "",
        "| FMU | doStep only | with inputs set and all outputs read |",
        "|---|---|---|",
    ]
    for name, label in labels.items():
        d, io = fmu[name]["do_step"], fmu[name]["with_io"]
        lines.append(
            f"| {label} | {d['us_per_step']:.0f} µs, real-time factor {d['real_time_factor']:.1f} | "
            f"{io['us_per_step']:.0f} µs, {io['real_time_factor']:.1f} |"
        )
    rtf, rtf_io = targets["fmu_real_time_factor"], targets["fmu_real_time_factor_with_io"]
    lines += [
        "",
        f"Targets (docs/PERFORMANCE.md): a real-time factor {rtf['target']} for doStep alone "
        f"({'met' if rtf['met'] else 'not met'} in this run) and {rtf_io['target']} with the inputs and outputs "
        f"({'met' if rtf_io['met'] else 'not met'}).",
    ]
    return "\n".join(lines) + "\n"


BLOCKS: dict[str, Callable[[], str]] = {
    "performance-figures": performance_figures,
    "fmu-cost": fmu_cost_table,
    "step-breakdown": step_breakdown,
    "scaling": scaling_table,
    "validation-summary": validation_summary,
    "stimulation": stimulation_table,
    "reference-agreement": reference_agreement_table,
    "reproduction-table": reproduction_table,
    "reproduction-count": reproduction_count,
    "reproduction-results": reproduction_results,
    "calibration-readings": calibration_readings,
    "calibration-result": calibration_result,
    "calibration-alternatives": calibration_alternatives,
    "reproduction-time": reproduction_time,
    "population-changes": population_changes,
    "population-reading": population_reading,
    "population-correlation": population_correlation,
    "fmu-variables": fmu_variables_table,
    "signals": signal_table_markdown,
}
"""Block name -> the function that makes its text."""


def update(path: Path) -> tuple[str, list[str]]:
    """The text of ``path`` with every block regenerated, and the names of the blocks that changed."""
    text = path.read_text(encoding="utf-8")
    stale: list[str] = []

    def fill(m: re.Match) -> str:
        name = m.group("name")
        if name not in BLOCKS:
            raise SystemExit(f"{path}: unknown generated block {name!r} (known: {', '.join(BLOCKS)})")
        body = BLOCKS[name]()
        if body != m.group("body"):
            stale.append(name)
        return m.group(1) + body + m.group(4)

    return BLOCK.sub(fill, text), stale


def doc_files() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def main(argv: list[str]) -> int:
    check = "--check" in argv
    problems = []
    for path in doc_files():
        new, stale = update(path)
        if stale and check:
            problems.append(f"{path.relative_to(ROOT)}: stale generated block(s) {', '.join(stale)}")
        elif stale:
            path.write_text(new, encoding="utf-8")
            print(f"updated {path.relative_to(ROOT)}: {', '.join(stale)}")
    for p in problems:
        print(p, file=sys.stderr)
    if problems:
        print("run `python docs/generate.py` to regenerate them", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
