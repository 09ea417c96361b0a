"""Subcommands of the FMU side: ``fmu build``, ``fmu check`` and ``fmu host``."""

from __future__ import annotations

import argparse
import zipfile
from pathlib import Path
from typing import Any

from exufinger.cli.common import CliError, print_json, resolved_params
from exufinger.cosim import tools, variables
from exufinger.simulation import interrupts

EXIT_PROBLEMS = 1
"""Exit status of ``fmu check`` when the FMU has problems."""


def cmd_build(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.exists() and not out.is_dir() and out.suffix.lower() != ".fmu":
        raise CliError(f"--out {out}: an existing file that is no .fmu; give a folder or a FILE.fmu to write")
    params = resolved_params(args, defaults=variables.fmu_default_params)
    path = tools.build_fmu(out, fmi=args.fmi, params=params)
    print(f"wrote {path} (FMI {args.fmi}.0 co-simulation)")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    path = Path(args.path)
    if path.is_dir():
        raise CliError(f"{path}: a folder, not an FMU file (give the .fmu file)")
    if not path.is_file():
        raise CliError(f"{path}: no such file")
    if not zipfile.is_zipfile(path):
        raise CliError(f"{path}: not an FMU (not a zip archive)")
    with zipfile.ZipFile(path) as z:
        if "modelDescription.xml" not in z.namelist():
            raise CliError(f"{path}: not an FMU (no modelDescription.xml in the archive)")
    # an interrupt waits for the check to end: raised inside fmpy or the FMU it would read as an FMU defect
    with interrupts.deferred():
        problems = tools.check_fmu(path)
    for p in problems:
        print(f"{path}: {p}")
    if problems:
        return EXIT_PROBLEMS
    print(f"{path}: ok (fmpy validate clean, DefaultExperiment smoke run ok)")
    return 0


def cmd_host(args: argparse.Namespace) -> int:
    try:
        record = tools.fmu_host_record(args.path)
    except ValueError as exc:
        raise CliError(str(exc)) from None
    env = tools.cxx_host_environment(record)
    if args.json:
        print_json({"cxx_host_environment": env, "record": record})
    elif not env:
        raise CliError(
            f"{args.path}: built with a Python without a shared libpython ({record.get('executable')}); "
            f"a C++ master cannot run it: rebuild it with a Python built with --enable-shared"
        )
    else:
        for key, value in env.items():
            print(f"{key}={value}")
    return 0


def add_commands(subparsers: Any, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser(
        "fmu",
        help="build and check the FMI co-simulation unit (see docs/FMU.md)",
        description="The finger as an FMI 2.0 or 3.0 co-simulation unit: build it, check it, "
        "and print what a C++ master needs to run it (docs/FMU.md).",
    )
    sub = p.add_subparsers(dest="fmu_command", required=True, metavar="FMU_COMMAND")
    b = sub.add_parser(
        "build",
        parents=[common],
        help="build the finger FMU",
        description="Build the finger FMU (FMI 2.0 with pythonfmu or FMI 3.0 with pythonfmu3). "
        "--set/--params choose the parameter set packed into the FMU; its FMU "
        "parameters start from those values. Without --params the packaged paper "
        "defaults are used with the FMU's numerics (symbolic user functions, "
        "adaptive steps, Newton tolerance 1e-5, moment-arm ropes, the kinematic tree wherever those allow it: "
        "exufinger.cosim.variables.FMU_NUMERICS); "
        "e.g. --set simulation.step_control=fixed restores the library's fixed "
        "0.1 ms steps.",
    )
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2, help="FMI version (default 2)")
    b.add_argument(
        "--out",
        default=".",
        metavar="PATH",
        help="the .fmu file to write, or a directory for ExufingerFingerFMI<version>.fmu (default .)",
    )
    b.set_defaults(func=cmd_build)
    c = sub.add_parser(
        "check",
        help="validate an FMU and run its DefaultExperiment",
        description="Run fmpy's validation, check descriptions and units, and simulate the "
        "DefaultExperiment; exit 1 on any problem.",
    )
    c.add_argument("path", help="the .fmu file")
    c.set_defaults(func=cmd_check)
    h = sub.add_parser(
        "host",
        help="print what a C++ master must set to run an FMU",
        description="Print the environment a C++ co-simulation master (ecos, libcosim, a "
        "container FMU, your own) needs for this FMU, one VARIABLE=value per line: "
        "the building Python's libpython to preload and its home (PYTHONHOME). "
        "Nothing else is needed: the FMU finds the packages of the environment it "
        "was built in by itself. Use it as "
        "`env $(exufinger fmu host X.fmu) MASTER ...`. --json adds the FMU's build "
        "record (exufinger and Python versions, site directories).",
    )
    h.add_argument("path", help="the .fmu file")
    h.add_argument("--json", action="store_true", help="print the environment and the build record as JSON")
    h.set_defaults(func=cmd_host)
