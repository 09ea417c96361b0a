"""What every subcommand shares: exit codes, the one-line error, parameter options and argument types."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path
from typing import Any, Callable

from exufinger.params import (
    NUMERICS,
    PRESETS,
    Params,
    default_params,
    drive_tables_from_csv,
    load_params,
    parse_overrides,
    with_numerics,
    with_overrides,
)
from exufinger.simulation import scenarios
from exufinger.simulation.files import WRITE_PROBE_PREFIX
from exufinger.simulation.runner import scenario_params

EXIT_INPUT = 2
EXIT_SIMULATION = 3


class CliError(Exception):
    """A one-line error for the user; ``code`` is the exit status."""

    def __init__(self, message: str, code: int = EXIT_INPUT):
        super().__init__(message)
        self.code = code


def common_parent() -> argparse.ArgumentParser:
    """Options shared by every command that builds a model."""
    p = argparse.ArgumentParser(add_help=False)
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override one parameter, dotted key and TOML value, e.g. --set tendon.FDS.speed=0.03 "
        "(m/s), --set passive.enabled=false, --set initial.MCP_deg=20. Units are SI except "
        "keys ending in _deg. Repeatable; see `exufinger params --json` for every key.",
    )
    p.add_argument(
        "--params",
        metavar="FILE",
        default=None,
        help="start from this complete parameter file (TOML or JSON as written by "
        "`exufinger params`) instead of a packaged preset",
    )
    p.add_argument(
        "--drive-csv",
        metavar="FILE",
        default=None,
        help="drive tables drive.TENDON from a CSV file with the header time,TENDON,... (e.g. time,FDS,FDP; time "
        "in s; values in N for drive.mode=force, 0..1 for excitation, mA for stimulation; linear between rows, "
        "held outside; tendons without a column keep their tables); see docs/MUSCLE.md",
    )
    p.add_argument(
        "--preset",
        choices=list(PRESETS),
        default=None,
        help="start from this packaged parameter preset (default paper): 'paper' reproduces the publication; "
        "'physiological' reads the passive torques at each joint's own angle, takes the moment arms of "
        "Ketchum et al. 1978 and adds the extensor EDC (every choice cited in "
        "src/exufinger/data/physiological.toml)",
    )
    p.add_argument(
        "--numerics",
        choices=list(NUMERICS),
        default=None,
        help="numerical methods on top of the starting parameters (--set still wins): 'fast', the packaged "
        "default (exudyn.symbolic user functions, adaptive steps, Newton tolerance 1e-6, moment-arm ropes wherever "
        "the routing allows them), or 'reference' (Python user functions, fixed 0.1 ms steps, Newton tolerance "
        "1e-8, the reeving system), against which the fast ones are verified (every reproduction row within "
        "0.01 deg and 1 ms); the model is the same",
    )
    return p


def base_params(
    args: argparse.Namespace, defaults: Callable[[str], Params] = default_params, fallback: str = "paper"
) -> Params:
    """``--params`` if given, else ``defaults(preset)`` for ``--preset`` (default ``fallback``: 'paper', or a
    scenario's own preset); giving both is an error."""
    preset = getattr(args, "preset", None)
    if getattr(args, "params", None) is not None:
        if preset is not None:
            raise CliError("--params and --preset both choose the starting parameters: give one of them")
        params = load_params(args.params)
    else:
        params = defaults(preset or fallback)
    numerics = getattr(args, "numerics", None)
    return params if numerics is None else with_numerics(params, numerics)


def overrides_of(args: argparse.Namespace) -> dict[str, Any]:
    """``--drive-csv``'s tables, then the ``--set`` overrides (which win)."""
    csv_file = getattr(args, "drive_csv", None)
    tables: dict[str, Any] = drive_tables_from_csv(csv_file) if csv_file is not None else {}
    return {**tables, **parse_overrides(getattr(args, "overrides", []) or [])}


def resolved_params(
    args: argparse.Namespace, scenario: str | None = None, defaults: Callable[[str], Params] = default_params
) -> Params:
    """The command's parameters: ``--params`` (or the ``--preset`` from ``defaults``), its ``--set``
    overrides and, if ``scenario`` is given, that scenario's own overrides."""
    if scenario is not None:
        fallback = scenarios.get(scenario).preset
        params = scenario_params(scenario, base_params(args, defaults, fallback), overrides_of(args))
    else:
        params = with_overrides(base_params(args, defaults), overrides_of(args))
    if getattr(args, "drive_csv", None) is not None and params.drive.mode == "length":
        raise CliError(
            "--drive-csv: drive.mode is 'length', which does not read the drive tables; add --set drive.mode=force, "
            "excitation or stimulation"
        )
    return params


def print_json(obj: Any) -> None:
    json.dump(obj, sys.stdout, indent=2)
    sys.stdout.write("\n")


def check_writable(out: Path) -> None:
    """Create ``out`` if needed and check that a file can be written there (a uniquely named probe, so
    that concurrent commands into one folder do not trip over each other)."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=WRITE_PROBE_PREFIX, dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise CliError(f"output directory {out}: not writable ({exc.strerror or exc})") from None


def bounded_int(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse type: a whole number in [lo, hi]."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value}: must be from {lo} to {hi}")
        return value

    return parse


def bounded_float(lo: float, hi: float) -> Callable[[str], float]:
    """An argparse type: a finite number in [lo, hi]."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not (math.isfinite(value) and lo <= value <= hi):
            raise argparse.ArgumentTypeError(f"{text}: must be a finite number from {lo:g} to {hi:g}")
        return value

    return parse
