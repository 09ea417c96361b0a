"""Subcommands that make pictures: ``animate`` and ``render``."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from exufinger import visual
from exufinger.cli.common import CliError, bounded_float, check_writable, resolved_params
from exufinger.simulation.files import writable_target
from exufinger.simulation.result import Result
from exufinger.simulation.runner import run_params


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a positive finite number")
    return v


def _non_negative(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be a finite time >= 0 s")
    return v


def _dpi(text: str) -> int:
    if not (text.isdigit() and 20 <= int(text) <= 400):
        raise argparse.ArgumentTypeError(f"{text!r}: expected a whole number from 20 to 400")
    return int(text)


def _size(text: str) -> tuple[int, int]:
    w, sep, h = text.lower().partition("x")
    if not (sep and w.isdigit() and h.isdigit() and 16 <= int(w) <= 4096 and 16 <= int(h) <= 4096):
        raise argparse.ArgumentTypeError(f"{text!r}: expected WIDTHxHEIGHT in pixels, each 16 to 4096, e.g. 800x600")
    return int(w), int(h)


def _run_for_picture(args: argparse.Namespace) -> Result:
    return run_params(resolved_params(args, args.scenario), args.scenario)


def _out_path(args: argparse.Namespace, default_suffix: str) -> Path:
    out = Path(args.out) if args.out else Path(f"{args.scenario}{default_suffix}")
    check_writable(out.parent if str(out.parent) else Path("."))
    writable_target(out)  # not a folder or a device: refused before the simulation
    return out


def cmd_animate(args: argparse.Namespace) -> int:
    out = _out_path(args, ".gif")
    try:
        visual.animation_writer(out, args.fps)
    except visual.VisualError as exc:
        raise CliError(str(exc)) from None
    talk = args.progress or sys.stderr.isatty()  # what it is doing, for a person watching
    if talk:
        print(f"animate: simulating {args.scenario} ...", file=sys.stderr, flush=True)
    result = _run_for_picture(args)
    try:
        n = len(visual.frame_times(result, args.fps, args.slowdown))
    except visual.VisualError as exc:
        raise CliError(str(exc)) from None
    if talk:
        print(f"animate: drawing {n} frames into {out} ...", file=sys.stderr, flush=True)
    try:
        visual.animate(result, out, fps=args.fps, slowdown=args.slowdown, dpi=args.dpi, show_progress=args.progress)
    except visual.VisualError as exc:
        raise CliError(str(exc)) from None
    print(
        f"{args.scenario}: wrote {out} ({len(visual.frame_times(result, args.fps, args.slowdown))} frames, "
        f"t = 0 to {result.t_stop:.3f} s, {result.stop_reason})"
    )
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    if args.interactive and not visual.display_available():
        raise CliError(
            "no display (DISPLAY / WAYLAND_DISPLAY not set): --interactive needs one; "
            "drop --interactive for a headless PNG"
        )
    out = None if args.interactive else _out_path(args, ".png")
    if out is not None and out.suffix.lower() != ".png":
        raise CliError(f"--out {out}: the image is written as PNG; give a .png file name")
    result = _run_for_picture(args)
    t = args.time
    if t is not None and t > result.t_stop + 1e-9:
        raise CliError(
            f"--time {t:g}: the run stopped at t = {result.t_stop:.4f} s ({result.stop_reason}); "
            f"allowed [0, {result.t_stop:.4f}] s"
        )
    try:
        if args.interactive:
            visual.show_interactive(result, t)
            return 0
        assert out is not None
        visual.render(result, out, time=t, size=args.size)
    except visual.VisualError as exc:
        raise CliError(str(exc)) from None
    print(f"{args.scenario}: wrote {out} (t = {result.t_stop if t is None else t:.4f} s)")
    return 0


MAX_FPS = 240.0
"""Highest frame rate [1/s] of ``exufinger animate``."""


def add_commands(subparsers: Any, common: argparse.ArgumentParser) -> None:
    """``exufinger animate`` and ``exufinger render``."""

    p = subparsers.add_parser(
        "animate",
        parents=[common],
        help="animate a scenario (GIF, or MP4 where ffmpeg is installed)",
        description="Simulate a scenario and write an animation of the finger (segments, joint circles, tendon "
        "courses, removed pulleys in grey, time stamp and joint angles) beside its angle traces.",
    )
    p.add_argument("scenario", help="scenario name (see `exufinger list`)")
    p.add_argument(
        "--out",
        metavar="FILE",
        help="FILE.gif (pillow) or FILE.mp4 (ffmpeg); default SCENARIO.gif in the current directory",
    )
    p.add_argument(
        "--fps",
        type=bounded_float(1.0, MAX_FPS),
        default=15.0,
        help=f"video frames per second, 1 to {MAX_FPS:g} (default 15)",
    )
    p.add_argument("--slowdown", type=_positive, default=8.0, help="video seconds per simulated second (default 8)")
    p.add_argument("--dpi", type=_dpi, default=80, help="resolution, 20 to 400 (default 80: 800 x 352 pixels)")
    p.add_argument("--progress", action="store_true", help="show progress even when stderr is not a terminal")
    p.set_defaults(func=cmd_animate)

    p = subparsers.add_parser(
        "render",
        parents=[common],
        help="image of a scenario from Exudyn's own renderer (headless)",
        description="Simulate a scenario and render the Exudyn model (bones, joints, the palmar tendons' ropes) at "
        "one time with Exudyn's software raytracer, which needs no display. An extensor (a dorsal moment-arm rope) "
        "has no geometry Exudyn draws: `exufinger animate` draws every tendon. --interactive opens Exudyn's "
        "interactive renderer instead, where a display exists.",
    )
    p.add_argument("scenario", help="scenario name (see `exufinger list`)")
    p.add_argument(
        "--time",
        type=_non_negative,
        default=None,
        metavar="T",
        help="time [s] of the image (default: the end of the run)",
    )
    p.add_argument("--out", metavar="FILE.png", help="output PNG; default SCENARIO.png in the current directory")
    p.add_argument(
        "--size", type=_size, default=(800, 600), metavar="WxH", help="image size in pixels (default 800x600)"
    )
    p.add_argument("--interactive", action="store_true", help="open Exudyn's interactive renderer (needs a display)")
    p.set_defaults(func=cmd_render)
