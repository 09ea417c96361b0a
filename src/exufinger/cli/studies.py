"""Subcommands of the studies: ``reproduce``, ``calibrate``, ``sweep``, ``moment-arms`` and ``validate``."""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from exufinger.cli.common import (
    EXIT_SIMULATION,
    CliError,
    base_params,
    bounded_float,
    bounded_int,
    check_writable,
    overrides_of,
    print_json,
    resolved_params,
)
from exufinger.params import DEFAULTS_RESOURCE, JOINTS
from exufinger.simulation import scenarios
from exufinger.simulation.files import ResultFolder, writable_target, write_atomic
from exufinger.studies import calibrate, moment_arms, reproduce, sweep

# ---------------------------------------------------------------------------------------------- reproduce


def cmd_reproduce(args: argparse.Namespace) -> int:
    check_writable(Path(args.out))
    rows = reproduce.reproduce(args.out, resolved_params(args), workers=args.workers)
    n_pass = sum(r.passed for r in rows)
    if args.json:
        print_json({"rows": [r.to_json() for r in rows]})
    else:
        for r in rows:
            print(
                f"{'PASS' if r.passed else 'FAIL'}  {r.scenario:<26s} {r.quantity:<52s} "
                f"paper {reproduce.cell(r.paper):>6s}  "
                f"model {reproduce.cell(r.model):>8s} {r.unit}  [{r.basis}]"
            )
        print(f"{n_pass}/{len(rows)} within tolerance; report: {Path(args.out) / 'REPORT.md'}")
    return 0


def add_reproduce(sub: Any, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "reproduce",
        parents=[common],
        help="rerun every experiment of the paper and write a report",
        description="Run every scenario of the registry (paper defaults unless --set/--params) and "
        "write DIR/REPORT.md (paper vs model table), DIR/reproduction.json, figures (PNG) "
        "and DIR/runs/*.csv. Angles in deg, times in s. DIR is replaced as a whole: an "
        "interrupted or failed run leaves the previous complete set.",
    )
    p.add_argument("--out", metavar="DIR", default="reproduction", help="output directory (default: reproduction/)")
    p.add_argument(
        "--workers",
        type=bounded_int(1, 1024),
        default=2,
        help="parallel simulation processes, at least 1 (default 2; never more than the runs)",
    )
    p.add_argument("--json", action="store_true", help="print the rows as JSON")
    p.set_defaults(func=cmd_reproduce)


# ---------------------------------------------------------------------------------------------- calibrate


def _report_evaluation(n: int, x: Any, states: dict[str, Any]) -> None:
    line = f"calibrate: eval {n:3d}  arms [mm] " + " ".join(f"{1e3 * v:6.3f}" for v in x)
    for name, st in states.items():
        line += f" | {name} t={st.t:.4f} s " + " ".join(f"{j} {v:+6.2f}" for j, v in st.change_deg.items())
    print(line, file=sys.stderr)


def cmd_calibrate(args: argparse.Namespace) -> int:
    params = resolved_params(args)
    if args.out:  # before the fit, not after it
        check_writable(Path(args.out).parent)
        writable_target(Path(args.out))
    start = dict(zip(calibrate.FREE, calibrate.arms_vector(params))) if args.start_from_params else None
    cal = calibrate.calibrate(
        params,
        prior_weight=args.prior_weight,
        max_nfev=args.max_evals,
        scenarios=tuple(args.fit),
        start=start,
        report=_report_evaluation,
        orders=tuple(calibrate.parse_order(o) for o in args.order),
    )
    if args.write_defaults:
        path = Path(str(resources.files("exufinger.data").joinpath(DEFAULTS_RESOURCE)))
        calibrate.write_defaults(cal.arms, path)
        print(f"calibrate: wrote moment arms to {path}", file=sys.stderr)
    record = cal.to_dict()
    if args.out:
        write_atomic(Path(args.out), json.dumps(record, indent=2) + "\n")
    for key, side in record["at_bound"].items():
        print(f"calibrate: {key} is at its {side} literature bound", file=sys.stderr)
    for order, holds in record["orders"].items():
        print(f"calibrate: order {order}: {'holds' if holds else 'VIOLATED'}", file=sys.stderr)
    print("calibration record (JSON; moment arms in m):", file=sys.stderr)
    print_json(record)
    return 0


def add_calibrate(sub: Any, common: argparse.ArgumentParser) -> None:
    doc = re.sub(r":\w+:`~?([^`]+)`", r"\1", calibrate.__doc__ or "")  # reST roles read as plain names
    p = sub.add_parser(
        "calibrate",
        parents=[common],
        help="fit the tendon moment arms to the paper's Fig. 6",
        description=" ".join(doc.replace("``", "'").split()),
    )
    p.add_argument(
        "--order",
        action="append",
        default=[],
        metavar="LARGER>SMALLER",
        help="an ordering constraint of the fit, e.g. --order 'FDP.PIP>FDS.PIP' (FDP's PIP arm above FDS's by at "
        "least 0.1 mm, as the anatomy has it); repeatable",
    )
    p.add_argument(
        "--prior-weight",
        type=bounded_float(0.0, 1e6),
        default=0.1,
        help="weight of the pull toward the middle of each literature range (default 0.1)",
    )
    p.add_argument(
        "--max-evals",
        type=bounded_int(1, 100000),
        default=60,
        help="scipy least_squares max_nfev (default 60); the finite-difference Jacobians (5 runs "
        "per iteration per fitted scenario) come on top; the default fit takes about 1 minute",
    )
    p.add_argument(
        "--fit",
        nargs="+",
        choices=list(calibrate.TARGETS),
        default=list(calibrate.DEFAULT_FIT),
        help=f"scenarios whose paper results are fitted (default: {' '.join(calibrate.DEFAULT_FIT)})",
    )
    p.add_argument(
        "--start-from-params",
        action="store_true",
        help="start from the moment arms of the parameters instead of Ketchum et al. (1978)",
    )
    p.add_argument(
        "--write-defaults",
        action="store_true",
        help="write the fitted arms into the packaged defaults (data/kamper2002.toml)",
    )
    p.add_argument("--out", metavar="FILE", help="also write the calibration record as JSON")
    p.set_defaults(func=cmd_calibrate)


# ---------------------------------------------------------------------------------------------- sweep


def sweep_summary_lines(res: sweep.SweepResult) -> list[str]:
    """The human summary of a sweep: runs, throughput, failures and each joint's net change."""
    lines = [
        f"{res.scenario}: {len(res.rows)} runs on {res.workers} worker(s) ({res.backend}) in "
        f"{res.wall_time:.1f} s, {res.throughput:.2f} simulations/s, {len(res.failed())} failed"
    ]
    ok = [r for r in res.rows if not r["error"]]
    for j in JOINTS:
        v = np.array([r[f"change_{j}_deg"] for r in ok])
        if v.size:
            mean, low, high = (round(float(x), 2) + 0.0 for x in (v.mean(), v.min(), v.max()))  # (no -0.00)
            lines.append(f"  net change {j}: mean {mean:7.2f} deg, min {low:7.2f}, max {high:7.2f}")
    return lines


def _unique_keys(pairs: list[tuple[str, Any]], option: str) -> dict[str, Any]:
    keys = [k for k, _ in pairs]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise CliError(f"{option} {', '.join(twice)}: given more than once (give each key once, with all its values)")
    return dict(pairs)


def cmd_sweep(args: argparse.Namespace) -> int:
    if args.grid and args.random:
        raise CliError("use either --grid or --random, not both")
    if args.grid:
        design = sweep.grid_design(_unique_keys([sweep.parse_grid(g) for g in args.grid], "--grid"))
    elif args.random:
        design = sweep.random_design(_unique_keys([sweep.parse_range(r) for r in args.random], "--random"),
                                     args.samples, args.seed)  # fmt: skip
    else:
        raise CliError("nothing to vary: give --grid KEY=LO:HI:N (or KEY=V1,V2,...) or --random KEY=LO:HI")
    check_writable(Path(args.out))
    ResultFolder(args.out, sweep.OUTPUT_PATTERNS, "sweep").check()  # before any run, not after
    show = args.progress or sys.stderr.isatty()
    base = base_params(args, fallback=scenarios.get(args.scenario).preset)
    res = sweep.sweep(
        design, args.scenario, base, overrides_of(args), workers=args.workers, mpi=args.mpi, progress=show
    )
    paths = res.write(args.out)
    if args.json:
        print_json(res.to_json_dict())
    else:
        for line in sweep_summary_lines(res):
            print(line)
        print("  wrote " + ", ".join(str(p) for p in paths))
    failed = res.failed()
    if failed and len(failed) == len(res.rows):
        raise CliError(f"every point of the sweep failed (the first: {failed[0]['error']})", code=EXIT_SIMULATION)
    return 0


def add_sweep(sub: Any, common: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "sweep",
        parents=[common],
        help="parameter study over any parameter (grid or random), in parallel",
        description="Simulate a scenario for every point of a grid or of random samples of any parameters "
        "(dotted keys as in --set; SI units except keys ending in _deg) through exudyn's "
        "ParameterVariation, and write DIR/sweep.csv, DIR/sweep.json (one row per run: the values, "
        "t_stop [s], net change and final angle of each joint [deg], max rope tension [N]) and "
        "DIR/sweep.png. For MPI start it as: mpiexec -n K python -m mpi4py.futures -m exufinger.cli.app "
        "sweep ... --mpi (K - 1 workers).",
    )
    p.add_argument("scenario", help="scenario name (see `exufinger list`)")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="KEY=LO:HI:N",
        help="vary KEY over N evenly spaced values from LO to HI, or over the listed values "
        "KEY=V1,V2,... (TOML syntax); repeatable: the full grid of all keys is run",
    )
    p.add_argument(
        "--random",
        action="append",
        default=[],
        metavar="KEY=LO:HI",
        help="draw KEY uniformly from [LO, HI]; repeatable; see --samples and --seed",
    )
    p.add_argument(
        "--samples", type=bounded_int(1, sweep.MAX_POINTS), default=20, help="number of random points (default 20)"
    )
    p.add_argument("--seed", type=bounded_int(0, 2**32 - 1), default=0, help="random seed, 0 to 2**32-1 (default 0)")
    p.add_argument(
        "--workers",
        type=bounded_int(1, 1024),
        default=os.cpu_count() or 1,
        help="parallel processes (default: the number of CPUs; 1 runs in this process)",
    )
    p.add_argument("--mpi", action="store_true", help="distribute over the MPI ranks of mpiexec (mpi4py)")
    p.add_argument("--out", metavar="DIR", default="sweep", help="output directory (default: sweep/)")
    p.add_argument("--json", action="store_true", help="print the table as JSON")
    p.add_argument("--progress", action="store_true", help="show the progress bar even when stderr is not a terminal")
    p.set_defaults(func=cmd_sweep)


# ---------------------------------------------------------------------------------------------- moment-arms


def _mm(value: dict[str, Any]) -> str:
    if value["high_mm"] > value["low_mm"]:
        return f"{value['low_mm']:g}-{value['high_mm']:g}"
    return f"{value['low_mm']:g}"


def cmd_moment_arms(args: argparse.Namespace) -> int:
    params = resolved_params(args, args.scenario)
    if args.out:
        check_writable(Path(args.out))
    data = {"scenario": args.scenario, **moment_arms.table(params)}
    if args.out:
        out = Path(args.out)
        stem = f"moment_arms_{args.scenario}" if args.scenario else "moment_arms"
        title = f"Moment arms ({args.scenario or 'defaults'})"
        data["files"] = {
            "plot": str(moment_arms.plot(data, out / f"{stem}.png", title=title)),
            "json": str(out / f"{stem}.json"),
        }
        write_atomic(out / f"{stem}.json", json.dumps(data, indent=2) + "\n")
    if args.json:
        print_json(data)
        return 0
    lo, hi = moment_arms.RANGE_DEG
    p = data["posture_deg"]
    print(
        f"moment arms -dL/dtheta over {lo:g}-{hi:g} deg of flexion [mm] (an extensor's as dL/dtheta) "
        f"(other joints at MCP {p['MCP']:g}, PIP {p['PIP']:g}, DIP {p['DIP']:g} deg)"
    )
    for tendon, joints in data["check"].items():
        for joint, c in joints.items():
            lit = "; ".join(f"{v['source']} {_mm(v)}" for v in c["literature"])
            span = "no literature" if c["bounds_mm"] is None else f"{c['bounds_mm'][0]:.1f} - {c['bounds_mm'][1]:.1f}"
            print(
                f"  {tendon} {joint}: {c['min_mm']:6.2f} - {c['max_mm']:6.2f}   bounds {span}  {c['status']}   ({lit})"
            )
    if args.out:
        print(f"  wrote {data['files']['plot']} and {data['files']['json']}")
    return 0


def add_moment_arms(sub: Any, common: argparse.ArgumentParser) -> None:
    lo, hi = moment_arms.RANGE_DEG
    p = sub.add_parser(
        "moment-arms",
        parents=[common],
        help="tendon moment arms of the model against the literature",
        description="Compute each tendon's moment arm -dL/dtheta [mm] at each joint it crosses over "
        f"{lo:g}-{hi:g} deg of flexion (the other joints at the initial posture) from the "
        "Exudyn path length (an extensor's as the magnitude it extends with), and compare with the literature "
        "values of data/targets.toml (Ketchum et al. 1978, An et al. 1979, MuJoCo MyoHand; for EDC Holzbaur et "
        "al. 2005 and MyoHand): inside, ON BOUND (within 0.01 mm of a bound), OUTSIDE, or 'no literature' for a "
        "tendon the table lacks.",
    )
    p.add_argument("scenario", nargs="?", help="apply this scenario's overrides first (default: packaged defaults)")
    p.add_argument("--json", action="store_true", help="print the table as JSON (arms in mm, angles in deg)")
    p.add_argument("--out", metavar="DIR", help="write DIR/moment_arms[_SCENARIO].png and .json")
    p.set_defaults(func=cmd_moment_arms)


# ---------------------------------------------------------------------------------------------- validate


def cmd_validate(args: argparse.Namespace) -> int:
    from exufinger.studies import validate

    check_writable(Path(args.out))
    checks = validate.validate(args.out, tuple(args.preset) if args.preset else tuple(validate.PRESETS))
    if args.json:
        print_json({"checks": [dataclasses.asdict(c) for c in checks]})
    else:
        for c in checks:
            print(
                f"{'PASS' if c.passed else 'FAIL'}  {c.preset:<13s} {c.data_set:<20s} {c.quantity:<40.40s} "
                f"published {reproduce.cell(c.published):>6s}  model {reproduce.cell(c.model):>8s}"
                + ("" if isinstance(c.model, str) else f" {c.unit}")
            )
        print(
            f"{sum(c.passed for c in checks)}/{len(checks)} checks passed; report: {Path(args.out) / 'VALIDATION.md'}"
        )
    return 0


def add_validate(sub: Any, common: argparse.ArgumentParser) -> None:
    from exufinger.params import PRESETS

    p = sub.add_parser(
        "validate",
        help="check the parameter presets against data the paper did not use",
        description="Check each packaged preset (paper, physiological) against independent data: single-tendon "
        "loading of cadaver fingers (Nimbarte et al. 2008: each joint's share of the flexion, in percent), the "
        "anatomical order of the moment arms, and the paper's Fig. 8 stimulation findings. Writes "
        "DIR/VALIDATION.md, DIR/validation.json and DIR/validation.png; DIR is replaced as a whole. Data, "
        "citations and tolerances: src/exufinger/data/validation.toml.",
    )
    p.add_argument("--out", metavar="DIR", default="validation", help="output directory (default: validation/)")
    p.add_argument(
        "--preset",
        action="append",
        choices=list(PRESETS),
        default=None,
        help="check only this preset (repeatable; default: every preset)",
    )
    p.add_argument("--json", action="store_true", help="print the checks as JSON")
    p.set_defaults(func=cmd_validate)


def add_commands(sub: Any, common: argparse.ArgumentParser) -> None:
    for add in (add_reproduce, add_calibrate, add_sweep, add_moment_arms, add_validate):
        add(sub, common)
