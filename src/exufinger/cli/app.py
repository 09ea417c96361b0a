"""Command line: ``exufinger SUBCOMMAND``; each subcommand maps onto one library function.

Errors in the input (bad parameters, unknown scenario or key, unreadable files) print one line to
stderr and exit 2; a simulation that cannot continue exits 3; an interrupt exits 130. No tracebacks.
The library never imports this package.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any, Callable

from exufinger import __version__
from exufinger.cli import fmu, pictures, report_interrupt, studies
from exufinger.cli.common import (
    EXIT_INPUT,
    EXIT_SIMULATION,
    CliError,
    check_writable,
    common_parent,
    print_json,
    resolved_params,
)
from exufinger.model.build import SimulationError
from exufinger.model.routing import resolved_export
from exufinger.params import ParameterError
from exufinger.simulation import interrupts, scenarios
from exufinger.simulation.files import OutputFolderError, writable_target

COMMAND_GROUPS = (studies, fmu, pictures)
"""Modules that add subcommands: each defines ``add_commands(subparsers, common)``."""


# ----------------------------------------------------------------------------------------------
# core commands


def cmd_list(args: argparse.Namespace) -> int:
    items = [
        {"name": s.name, "group": s.group, "preset": s.preset, "description": s.description, "paper": s.paper}
        for s in scenarios.all_scenarios()
    ]
    if args.json:
        print_json(items)
    else:
        width = max(len(s["name"]) for s in items)
        for s in items:
            preset = "" if s["preset"] == "paper" else f" (preset {s['preset']})"
            print(f"{s['name']:<{width}}  {s['description']}{preset}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from exufinger.simulation.runner import run_params

    params = resolved_params(args, args.scenario)
    if args.out:
        check_writable(Path(args.out))
        for suffix in (".csv", ".json", ".partial.csv"):  # all can be written: never a new CSV beside an old JSON
            writable_target(Path(args.out) / f"{args.scenario}{suffix}")
    try:
        result = run_params(params, args.scenario)
    except SimulationError as exc:
        if args.out and exc.partial is not None:
            partial = exc.partial.to_csv(Path(args.out) / f"{args.scenario}.partial.csv")
            earlier = Path(args.out) / f"{args.scenario}.csv"
            note = f" ({earlier.name} and .json there are an earlier run's)" if earlier.exists() else ""
            exc.args = (f"{exc}; partial result written to {partial}{note}",)
        elif exc.partial is not None:
            exc.args = (f"{exc} (--out DIR keeps the partial result)",)
        raise
    if args.out:
        out = Path(args.out)
        result.to_csv(out / f"{args.scenario}.csv")
        result.to_json(out / f"{args.scenario}.json")
        (out / f"{args.scenario}.partial.csv").unlink(missing_ok=True)  # an earlier failed run's
    summary = result.summary()
    if args.json:
        print_json(summary)
    else:
        ch, fin, cross = summary["change_deg"], summary["final_deg"], summary["stop_crossing"]
        print(f"{args.scenario}: stopped at t = {summary['t_stop']:.3f} s ({summary['stop_reason']}), the last sample")
        for j in ("MCP", "PIP", "DIP"):
            print(f"  {j}: {_shown(fin[j], 2):7.2f} deg (change {_shown(ch[j], 2):+7.2f} deg)")
        if summary["stop_reason"] == "stop_angle":
            print(
                f"  interpolated crossing of the stop angle (as in the reproduction report): t = {cross['t']:.3f} s, "
                + ", ".join(f"{j} {_shown(cross['change_deg'][j], 2):+.2f}" for j in ("MCP", "PIP", "DIP"))
                + " deg"
            )
        print("  max tension: " + ", ".join(f"{k} {v:.3f} N" for k, v in summary["max_tension_N"].items()))
        if args.out:
            print(f"  wrote {Path(args.out) / (args.scenario + '.csv')} and .json")
    return 0


def cmd_params(args: argparse.Namespace) -> int:
    from exufinger.params import to_toml

    params = resolved_params(args, args.scenario)
    if args.toml:
        sys.stdout.write(to_toml(params))
    else:
        print_json(resolved_export(params))
    return 0


class _Parser(argparse.ArgumentParser):
    """Usage errors as one line (and exit 2), like every other input error."""

    def error(self, message: str):
        self.exit(EXIT_INPUT, f"{self.prog}: error: {' '.join(message.split())} (see {self.prog} --help)\n")


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split())


def _shown(value: float, digits: int) -> float:
    """``value`` rounded to ``digits`` decimals, a negative zero as zero (no '-0.00' in the output)."""
    return round(value, digits) + 0.0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="exufinger",
        description="Index-finger model of Kamper, Hornby & Rymer (2002) in Exudyn: FDS and FDP ropes shortened "
        "at constant speed (FDS 3.4 cm/s, FDP 20 % faster, 0.3 mm slack), passive joint torques "
        "of the paper's eq. (1)/Table 2. Angles are reported in degrees of flexion.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub: Any = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    common = common_parent()

    _add_model_commands(sub, common)
    for group in COMMAND_GROUPS:
        group.add_commands(sub, common)
    return parser


def _add_model_commands(sub: Any, common: argparse.ArgumentParser) -> None:
    """The subcommands on one scenario: list, run, params."""
    p = sub.add_parser(
        "list",
        help="list the scenarios (the paper's experiments, and a few beyond it)",
        description="List the scenarios: one per experiment of the paper, plus single-muscle stimulation and "
        "active extension (name, group and what it reproduces); run one with `exufinger run NAME`.",
    )
    p.add_argument("--json", action="store_true", help="print a JSON list")
    p.set_defaults(func=cmd_list)

    p = sub.add_parser(
        "run",
        parents=[common],
        help="simulate one scenario",
        description="Simulate a scenario until a joint reaches the stop angle (default 80 deg) "
        "or the time limit (default 2 s).",
    )
    p.add_argument("scenario", help="scenario name (see `exufinger list`)")
    p.add_argument(
        "--out",
        metavar="DIR",
        help="write DIR/SCENARIO.csv (time [s] first, units in the header) and DIR/SCENARIO.json (the summary)",
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print the summary as JSON: scenario, t_stop [s] (the last sample), stop_reason, initial_deg, final_deg, "
        "change_deg, stop_crossing (time [s] and net changes [deg] at the interpolated crossing of "
        "the stop angle, as in the reproduction report), max_tension_N",
    )
    p.set_defaults(func=cmd_run)

    p = sub.add_parser(
        "params",
        parents=[common],
        help="print the resolved parameters (JSON by default)",
        description="Print every number the model uses, including each tendon's ordered path, "
        "as JSON (default) or TOML.",
    )
    p.add_argument("scenario", nargs="?", help="apply this scenario's overrides first")
    fmt = p.add_mutually_exclusive_group()
    fmt.add_argument("--json", action="store_true", help="JSON with tendon paths (the default)")
    fmt.add_argument("--toml", action="store_true", help="TOML loadable with --params")
    p.set_defaults(func=cmd_params)


def _command_parser(parser: argparse.ArgumentParser, args: argparse.Namespace) -> argparse.ArgumentParser:
    """The parser of the (sub)command ``args`` selected, e.g. that of ``fmu build``."""
    while True:
        action = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)), None)
        name = getattr(args, action.dest, None) if action is not None else None
        if action is None or name not in action.choices:
            return parser
        parser = action.choices[name]


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv`` and run the subcommand; every error is one line on stderr and an exit status."""
    try:
        return _run(argv)
    except (KeyboardInterrupt, interrupts.Terminated) as exc:
        return report_interrupt(exc)


def _run(argv: list[str] | None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:  # reported by the subcommand, whose --help lists its options
        _command_parser(parser, args).error(f"unrecognized arguments: {' '.join(unknown)}")
    for option in ("params", "out"):
        if getattr(args, option, None) == "":
            _command_parser(parser, args).error(f"--{option}: empty path (give a file or folder name)")
    func: Callable[[argparse.Namespace], int] = args.func
    try:
        return func(args)
    except (ParameterError, scenarios.UnknownScenario, OutputFolderError) as exc:
        print(f"exufinger: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except CliError as exc:
        print(f"exufinger: error: {_one_line(exc)}", file=sys.stderr)
        return exc.code
    except SimulationError as exc:
        interrupts.raise_if_interrupted()
        print(f"exufinger: simulation error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_SIMULATION
    except BrokenPipeError:
        return 0
    except OSError as exc:  # e.g. the disk filled up while writing a result
        interrupts.raise_if_interrupted()
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"exufinger: error: {where}{exc.strerror or _one_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except Exception:
        interrupts.raise_if_interrupted()  # an error a library made out of an interrupt is the interrupt
        raise


if __name__ == "__main__":  # python -m exufinger.cli.app (e.g. under mpi4py.futures)
    from exufinger.cli import console

    sys.exit(console())
